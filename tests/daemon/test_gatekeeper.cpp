// The gatekeeper's answer to a handshake: room on the socket, then (with CURVE) the key.
#include <gtest/gtest.h>

#include "gatekeeper.h"

namespace phasecast::daemon {
namespace {

const std::string kOperator(32, 'o'), kPlanner(32, 'p'), kStranger(32, 's');

Gatekeeper::Keys keys() { return {{kPlanner}, {kOperator}}; }

std::string refusal(Gatekeeper::Door door, const std::string& key, std::int64_t open = 1, bool curve = true) {
  return Gatekeeper::refusal(door, open, 10, curve, curve ? "CURVE" : "NULL", key, keys());
}

TEST(Gatekeeper, ControlKeysOpenEveryDoorClientKeysOnlyTheDataOnes) {
  for (auto door : {Gatekeeper::kPose, Gatekeeper::kForecast, Gatekeeper::kControl})
    EXPECT_EQ(refusal(door, kOperator), "") << Gatekeeper::door_name(door);
  EXPECT_EQ(refusal(Gatekeeper::kPose, kPlanner), "");
  EXPECT_EQ(refusal(Gatekeeper::kForecast, kPlanner), "");
  EXPECT_EQ(refusal(Gatekeeper::kControl, kPlanner), "key not among security.control_clients");
  EXPECT_EQ(refusal(Gatekeeper::kForecast, kStranger), "key not among security.clients or security.control_clients");
  EXPECT_EQ(refusal(Gatekeeper::kControl, kStranger), "key not among security.control_clients");
}

TEST(Gatekeeper, ASocketAtItsLimitRefusesTheNextConnectionWhateverItsKey) {
  // `open` counts the connection asking: the 10th of 10 is in, the 11th is not.
  EXPECT_EQ(refusal(Gatekeeper::kPose, kOperator, 10), "");
  EXPECT_EQ(refusal(Gatekeeper::kPose, kOperator, 11), "10 connections already (zmq.max_connections = 10)");
  EXPECT_EQ(refusal(Gatekeeper::kControl, "", 11, false), "10 connections already (zmq.max_connections = 10)");
}

TEST(Gatekeeper, WithoutCurveAnyConnectionWithRoomIsIn) {
  EXPECT_EQ(refusal(Gatekeeper::kControl, "", 1, false), "");
  EXPECT_EQ(refusal(Gatekeeper::kPose, "", 10, false), "");
  // With CURVE on, a handshake of another mechanism is refused (ZeroMQ refuses it first).
  EXPECT_EQ(Gatekeeper::refusal(Gatekeeper::kPose, 1, 10, true, "NULL", "", keys()), "mechanism NULL, not CURVE");
}

}  // namespace
}  // namespace phasecast::daemon
