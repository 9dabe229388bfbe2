// The C++ client library's three roles against a real phasecastd: what a planner and a
// source written on phasecast/client.h see.
#include <gtest/gtest.h>

#include "daemon_fixture.h"
#include "phasecast/client.h"

namespace phasecast::test {
namespace {

/// A daemon that publishes 5 steps of angles, root and positions with their std.
DaemonProcess positions_daemon(const TempDir& dir) {
  return DaemonProcess(dir, {}, "[forecast]\noutputs = [\"angles\", \"root\", \"positions\", \"positions_std\"]\n"
                                "steps = 5\n");
}

/// Frame i of a walk of the default model, with a root walking at 1 m/s along x.
std::pair<std::vector<double>, proto::RootWire> walking(std::uint64_t i) {
  const proto::PoseFrame f = model_frame("x", i);
  proto::RootWire root;
  root.position_m = {static_cast<double>(i) / 60.0, 0.9, 0.0};
  return {f.q, root};
}

TEST(Client, ASourceAndASubscriberOnTheClientLibraryServeAPlanner) {
  TempDir dir;
  DaemonProcess d = positions_daemon(dir);
  client::Subscriber sub({.endpoint = d.forecast, .streams = {"walker"}, .control = d.control});
  ASSERT_NE(sub.status(), nullptr) << "the subscriber asked for the names at start";
  EXPECT_FALSE(sub.names()->joints.empty());
  client::Source walker("walker", {.endpoint = d.pose});
  client::Source other("walker2", {.endpoint = d.pose});  // ZeroMQ's prefix match would let it in
  // The subscriber may join a few frames late (ZeroMQ connects in the background): every
  // forecast from the first it got on, in order, and only the stream it asked for.
  constexpr std::uint64_t kFrames = 90;
  std::vector<client::Forecast> got;
  for (std::uint64_t i = 0; i < kFrames; ++i) {
    const auto [q, root] = walking(i);
    walker.send(q, 100.0 + static_cast<double>(i) / 60.0, root);
    other.send(q, 100.0 + static_cast<double>(i) / 60.0, root);
    while (auto f = sub.next(0ms)) got.push_back(std::move(*f));
  }
  while (got.empty() || got.back().message().seq + 1 < kFrames)
    if (auto f = sub.next(5s)) got.push_back(std::move(*f));
    else break;
  ASSERT_FALSE(got.empty()) << d.process().log();
  EXPECT_LT(got.front().message().seq, 30u);
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].stream(), "walker");
    EXPECT_EQ(got[k].message().seq, got.front().message().seq + k);
  }
  const client::Forecast& last = got.back();
  const proto::ForecastMessage& m = last.message();
  ASSERT_EQ(m.n, 5);
  // Every lookup is the wire's flat block at the place docs/protocol.md gives.
  const auto& channels = last.channels();
  ASSERT_EQ(channels.size(), static_cast<std::size_t>(m.d));
  EXPECT_EQ(last.channel(5, channels[3]).mean_deg, m.mean[4 * m.d + 3]);
  const auto& joints = last.joints();
  ASSERT_EQ(joints.size(), static_cast<std::size_t>(m.p));
  const client::Point hand = last.joint(5, joints.back());
  EXPECT_EQ(hand.mean_m[1], m.position[(4 * m.p + m.p - 1) * 3 + 1]);
  EXPECT_GT(hand.std_m[0], 0.0f);
  // Now: the frame's own pose, its body root where the frame put it.
  const client::Point root_now = last.joint_now(joints.front());
  EXPECT_NEAR(root_now.mean_m[0], static_cast<double>(m.seq) / 60.0, 1e-6);
  EXPECT_NEAR(root_now.mean_m[1], 0.9, 1e-6);
  EXPECT_EQ(last.joint_now(joints.back()).mean_m[2], m.position_now[(m.p - 1) * 3 + 2]);
  EXPECT_NEAR(last.t_of(5), m.t + 0.5, 1e-9);
  EXPECT_GT(last.root(5).mean_m[0], last.root(1).mean_m[0]) << "the root walks along +x";
}

TEST(Client, ControlAsksResetsAndNamesWhatItRefuses) {
  TempDir dir;
  DaemonProcess d(dir);
  client::Control control(d.control, 10s);
  const proto::DaemonStatus status = control.status();
  EXPECT_EQ(status.channels.size(), 56u);
  client::Source src("s", {.endpoint = d.pose});
  zmq::socket_t sub = d.subscriber();
  for (std::uint64_t i = 0; i < 5; ++i) src.send(model_frame("s", i).q, 100.0 + static_cast<double>(i) / 60.0);
  ASSERT_EQ(DaemonProcess::collect(sub, 5).size(), 5u);
  EXPECT_TRUE(control.reset("s"));
  EXPECT_FALSE(control.reset("nobody"));
  try {
    control.reload("no-such-model.pcm");
    ADD_FAILURE() << "a model that does not exist was loaded";
  } catch (const client::ControlError& e) {
    EXPECT_NE(std::string(e.what()).find("reload: "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no models directory"), std::string::npos) << e.what();
  }
}

TEST(Client, ADaemonThatIsNotThereIsATimeoutWithinItsTime) {
  const auto port = free_endpoints(1).front();
  client::Control control(port, 300ms);
  const auto start = std::chrono::steady_clock::now();
  EXPECT_THROW(control.status(), client::TimeoutError);
  EXPECT_LT(std::chrono::steady_clock::now() - start, 5s);
}

}  // namespace
}  // namespace phasecast::test
