// The client library's roles against in-process peers (inproc sockets of one context):
// what they send and how they read, with no daemon.
#include <gtest/gtest.h>
#include <msgpack.hpp>

#include <cmath>
#include <cstdlib>
#include <future>
#include <limits>

#include "phasecast/client.h"

namespace phasecast::client {
namespace {

using namespace std::chrono_literals;

/// PHASECAST_ENDPOINTS set for the test's scope, restored after.
class ScopedEndpoints {
 public:
  explicit ScopedEndpoints(const char* value) {
    if (const char* old = std::getenv("PHASECAST_ENDPOINTS")) old_ = old;
    ::setenv("PHASECAST_ENDPOINTS", value, 1);
  }
  ~ScopedEndpoints() {
    if (old_) ::setenv("PHASECAST_ENDPOINTS", old_->c_str(), 1);
    else ::unsetenv("PHASECAST_ENDPOINTS");
  }

 private:
  std::optional<std::string> old_;
};

TEST(ClientEndpoints, TheEnvironmentNamesSomeRolesAndTheDefaultsTheOthers) {
  ScopedEndpoints env("forecast=tcp://10.0.0.5:6000,,control=ipc:///run/pc");
  EXPECT_EQ(endpoint_of(Role::kPose), kPoseEndpoint);
  EXPECT_EQ(endpoint_of(Role::kForecast), "tcp://10.0.0.5:6000");
  EXPECT_EQ(endpoint_of(Role::kControl), "ipc:///run/pc");
}

TEST(ClientEndpoints, AnEntryOfNoRoleIsRefusedByName) {
  for (const char* bad : {"ctrl=tcp://x:1", "pose", "pose="}) {
    ScopedEndpoints env(bad);
    try {
      endpoint_of(Role::kPose);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos) << e.what();
    }
  }
}

/// A forecast of 2 steps, 3 channels and 2 joints whose every value says where it sits.
proto::ForecastMessage two_step_forecast() {
  proto::ForecastMessage m;
  m.stream = "walker";
  m.t = 10.0;
  m.dt = 0.25;
  m.n = 2;
  m.d = 3;
  m.p = 2;
  for (int k = 0; k < 2; ++k) {
    for (int c = 0; c < 3; ++c) {
      m.mean.push_back(static_cast<float>(100 * k + c));
      m.std.push_back(static_cast<float>(0.5 + 100 * k + c));
    }
    for (int a = 0; a < 3; ++a) {
      m.root_position.push_back(static_cast<float>(10 * k + a));
      m.root_position_std.push_back(static_cast<float>(0.1 * (10 * k + a)));
    }
    for (int j = 0; j < 2; ++j)
      for (int a = 0; a < 3; ++a) {
        m.position.push_back(static_cast<float>(100 * k + 10 * j + a));
        m.position_std.push_back(static_cast<float>(0.01 * (100 * k + 10 * j + a)));
      }
  }
  return m;
}

std::shared_ptr<const Names> names() {
  return std::make_shared<const Names>(
      Names{{"a.rx", "b.rx", "c.rz"}, {"root", "hand"}, {{"child", {"root", "wrist"}}}});
}

TEST(ClientForecast, LooksUpEveryBlockByStepAndName) {
  const Forecast f(two_step_forecast(), names());
  EXPECT_DOUBLE_EQ(f.t_of(2), 10.5);
  EXPECT_EQ(f.channel(2, "c.rz").mean_deg, 102.0f);
  EXPECT_EQ(f.channel(2, "c.rz").std_deg, 102.5f);
  const Point hand = f.joint(2, "hand");
  EXPECT_EQ(hand.mean_m, (std::array<float, 3>{110.0f, 111.0f, 112.0f}));
  EXPECT_FLOAT_EQ(hand.std_m[2], 1.12f);
  EXPECT_EQ(f.root(1).mean_m, (std::array<float, 3>{0.0f, 1.0f, 2.0f}));
  EXPECT_FLOAT_EQ(f.root(2).std_m[0], 1.0f);
  EXPECT_THROW(f.joint_now("hand"), std::out_of_range) << "no position_now (an older daemon)";
  proto::ForecastMessage with_now = two_step_forecast();
  with_now.position_now = {0, 1, 2, 7, 8, 9};
  EXPECT_EQ(Forecast(with_now, names()).joint_now("hand").mean_m, (std::array<float, 3>{7.0f, 8.0f, 9.0f}));
}

TEST(ClientForecast, AStepOrANameNotServedIsRefusedNamingIt) {
  const Forecast f(two_step_forecast(), names());
  EXPECT_THROW(f.t_of(0), std::out_of_range);
  EXPECT_THROW(f.t_of(3), std::out_of_range);
  try {
    f.joint(1, "knee");
    ADD_FAILURE() << "an unknown joint was found";
  } catch (const std::out_of_range& e) {
    EXPECT_NE(std::string(e.what()).find("joint 'knee' is not one of the 2"), std::string::npos) << e.what();
  }
  proto::ForecastMessage angles_only = two_step_forecast();
  angles_only.position.clear();
  angles_only.p = 0;
  EXPECT_THROW(Forecast(angles_only, names()).joint(1, "hand"), std::out_of_range);
  EXPECT_THROW(Forecast(two_step_forecast(), nullptr).channel(1, "a.rx"), std::out_of_range);  // no names yet
}

TEST(ClientForecast, PositionsOnANamedSkeletonAreItsJoints) {
  proto::ForecastMessage m = two_step_forecast();
  m.skeleton = "child";
  const Forecast f(m, names());
  EXPECT_EQ(f.joint(1, "wrist").mean_m[0], 10.0f);
  EXPECT_THROW(f.joint(1, "hand"), std::out_of_range);
}

std::vector<std::uint8_t> bytes_of(const zmq::message_t& m) {
  const auto* p = static_cast<const std::uint8_t*>(m.data());
  return {p, p + m.size()};
}

void publish(zmq::socket_t& pub, std::string_view topic, const std::vector<std::uint8_t>& payload) {
  send_message(pub, topic, payload);
}

/// A forecast payload of protocol version `v`, built by hand.
std::vector<std::uint8_t> forecast_of_version(int v) {
  msgpack::sbuffer buf;
  msgpack::packer<msgpack::sbuffer> pk(buf);
  pk.pack_map(2);
  pk.pack(std::string("v")), pk.pack(v);
  pk.pack(std::string("stream")), pk.pack(std::string("walker"));
  const auto* p = reinterpret_cast<const std::uint8_t*>(buf.data());
  return {p, p + buf.size()};
}

class ClientSubscriber : public ::testing::Test {
 protected:
  /// A Subscriber of `streams` on an inproc publisher, joined: it has read a status.
  Subscriber joined(std::vector<std::string> streams) {
    Subscriber sub({.endpoint = "inproc://forecast", .streams = std::move(streams), .control = "-"}, ctx);
    proto::DaemonStatus status;
    status.channels = {"a.rx", "b.rx", "c.rz"};
    status.joints = {"root", "hand"};
    for (int i = 0; i < 200 && !sub.status(); ++i) {
      publish(pub, proto::kStatusTopic, proto::encode_status(status));
      sub.next(5ms);
    }
    if (!sub.status()) ADD_FAILURE() << "the subscriber never joined";
    return sub;
  }
  zmq::context_t ctx;
  zmq::socket_t pub = [this] {
    zmq::socket_t s(ctx, zmq::socket_type::pub);
    s.bind("inproc://forecast");
    return s;
  }();
};

TEST_F(ClientSubscriber, GetsExactlyTheStreamsAskedForWithTheStatusNames) {
  Subscriber sub = joined({"walker"});
  proto::ForecastMessage m = two_step_forecast();
  m.stream = "walker2";  // ZeroMQ's prefix match would let it in
  publish(pub, proto::forecast_topic(m.stream), proto::encode_forecast(m));
  m.stream = "walker";
  m.seq = 7;
  publish(pub, proto::forecast_topic(m.stream), proto::encode_forecast(m));
  const auto f = sub.next(2s);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->stream(), "walker");
  EXPECT_EQ(f->message().seq, 7u);
  EXPECT_EQ(f->joint(2, "hand").mean_m[0], 110.0f);
  EXPECT_FALSE(sub.next(50ms));
}

TEST_F(ClientSubscriber, AForecastOfAnotherProtocolVersionIsAProtocolError) {
  Subscriber sub = joined({});
  publish(pub, "forecast/walker", forecast_of_version(2));
  try {
    sub.next(2s);
    ADD_FAILURE() << "a version 2 forecast was read";
  } catch (const ProtocolError& e) {
    EXPECT_NE(std::string(e.what()).find("forecast on 'forecast/walker'"), std::string::npos) << e.what();
  }
}

class ClientSource : public ::testing::Test {
 protected:
  /// A Source on the fake daemon's socket, which a daemon polls (a ZeroMQ socket attaches a
  /// new peer and sends it its subscriptions only when its owner calls into it).
  Source connected(const std::string& stream, SourceOptions options) {
    auto made = std::async(std::launch::async, [&] { return Source(stream, options, ctx); });
    while (made.wait_for(1ms) != std::future_status::ready) (void)sub.get(zmq::sockopt::events);
    return made.get();
  }
  /// The next pose frame the fake daemon received.
  proto::PoseFrame received() {
    EXPECT_TRUE(wait_readable(sub, 2s));
    auto parts = receive_multipart(sub);
    EXPECT_EQ(parts.size(), 2u);
    auto d = proto::decode_pose(parts.at(0).to_string_view(), bytes_of(parts.at(1)));
    if (auto* rej = std::get_if<proto::Rejection>(&d)) ADD_FAILURE() << "the daemon would drop it: " << rej->detail;
    return std::get<proto::PoseFrame>(d);
  }
  zmq::context_t ctx;
  zmq::socket_t sub = [this] {
    zmq::socket_t s(ctx, zmq::socket_type::sub);
    s.set(zmq::sockopt::subscribe, "pose/");
    s.bind("inproc://pose");
    return s;
  }();
};

TEST_F(ClientSource, SendsFramesWithIncreasingSeqAndTheirNames) {
  Source src = connected("walker", {.endpoint = "inproc://pose", .channels = {"a.rx", "b.rx"}, .skeleton = "child"});
  const std::array<double, 2> q{1.5, std::numeric_limits<double>::quiet_NaN()};
  EXPECT_EQ(src.send(q, 1.0), 0u);
  EXPECT_EQ(src.send(std::map<std::string, double>{{"c.rz", 3.0}}, 1.5, proto::RootWire{.position_m = {1.0, 0.0, 2.0}}), 1u);
  const proto::PoseFrame first = received();
  EXPECT_EQ(first.stream, "walker");
  EXPECT_EQ(first.seq, 0u);
  EXPECT_EQ(first.channels, (std::vector<std::string>{"a.rx", "b.rx"}));
  EXPECT_TRUE(std::isnan(first.q[1]));
  EXPECT_EQ(first.skeleton, "child");
  const proto::PoseFrame second = received();
  EXPECT_EQ(second.seq, 1u);
  EXPECT_EQ(second.t, 1.5);
  EXPECT_EQ(second.channels, (std::vector<std::string>{"c.rz"}));
  ASSERT_TRUE(second.root);
  EXPECT_EQ(second.root->position_m[2], 2.0);
}

TEST_F(ClientSource, ABadFrameIsRefusedBeforeAnythingIsSent) {
  Source src = connected("walker", {.endpoint = "inproc://pose", .channels = {"a.rx", "b.rx"}});
  const std::array<double, 2> q{1.0, 2.0};
  src.send(q, 2.0);
  EXPECT_THROW(src.send(q, 2.0), std::invalid_argument);  // t does not increase
  const std::array<double, 2> inf{1.0, std::numeric_limits<double>::infinity()};
  EXPECT_THROW(src.send(inf, 3.0), std::invalid_argument);
  EXPECT_THROW(src.send(q, 3.0, proto::RootWire{.quat_xyzw = {0.0, 0.0, 0.0, 0.0}}), std::invalid_argument);
  const std::array<double, 3> three{1.0, 2.0, 3.0};
  EXPECT_THROW(src.send(three, 3.0), std::invalid_argument);
  EXPECT_EQ(src.send(q, 3.0), 1u);  // the refused took no seq
  EXPECT_EQ(received().seq, 0u);
  EXPECT_EQ(received().seq, 1u);
  EXPECT_FALSE(wait_readable(sub, 50ms));
  EXPECT_THROW(Source("not a name", {.endpoint = "inproc://pose"}, ctx), std::invalid_argument);
}

TEST(ClientSourceAlone, NoDaemonIsATimeoutNamingTheEndpoint) {
  zmq::context_t ctx;
  try {
    Source src("walker", {.endpoint = "inproc://nobody", .connect_timeout = 200ms}, ctx);
    ADD_FAILURE() << "a source connected to nothing";
  } catch (const TimeoutError& e) {
    EXPECT_NE(std::string(e.what()).find("no phasecastd subscribed at inproc://nobody within 0.2 s"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace phasecast::client
