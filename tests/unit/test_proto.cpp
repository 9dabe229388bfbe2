#include <gtest/gtest.h>
#include <msgpack.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "phasecast/proto/messages.h"

namespace phasecast::proto {
namespace {

PoseFrame frame() {
  PoseFrame f;
  f.stream = "walker-1.a_b";
  f.seq = 42;
  f.t = 12.5;
  f.q = {1.0, -2.5, std::numeric_limits<double>::quiet_NaN(), 180.0};
  return f;
}

/// A payload built by hand, for the malformed cases.
template <typename Fill>
std::vector<std::uint8_t> build(int entries, Fill&& fill) {
  msgpack::sbuffer buf;
  msgpack::packer<msgpack::sbuffer> pk(buf);
  pk.pack_map(static_cast<uint32_t>(entries));
  fill(pk);
  return {reinterpret_cast<const std::uint8_t*>(buf.data()), reinterpret_cast<const std::uint8_t*>(buf.data()) + buf.size()};
}

void expect_rejected(const Decoded<PoseFrame>& d, DecodeError reason, const std::string& needle = "") {
  ASSERT_TRUE(std::holds_alternative<Rejection>(d)) << "expected " << to_string(reason);
  const Rejection& r = std::get<Rejection>(d);
  EXPECT_EQ(r.reason, reason) << to_string(r.reason) << ": " << r.detail;
  if (!needle.empty()) {
    EXPECT_NE(r.detail.find(needle), std::string::npos) << r.detail;
  }
}

TEST(Proto, PoseTopicAndItsStreamIdRoundTrip) {
  EXPECT_EQ(pose_topic("walker"), "pose/walker");
  EXPECT_EQ(pose_topic_stream(pose_topic("walker")), "walker");
  EXPECT_EQ(pose_topic_stream("forecast/walker"), "") << "not a pose topic";
  EXPECT_EQ(pose_topic_stream("pose"), "");
}

TEST(Proto, PoseRoundTripKeepsNanAndOptionalChannels) {
  PoseFrame f = frame();
  auto d = decode_pose(pose_topic(f.stream), encode_pose(f));
  ASSERT_TRUE(std::holds_alternative<PoseFrame>(d)) << std::get<Rejection>(d).detail;
  const PoseFrame& g = std::get<PoseFrame>(d);
  EXPECT_EQ(g.stream, f.stream);
  EXPECT_EQ(g.seq, 42u);
  EXPECT_EQ(g.t, 12.5);
  ASSERT_EQ(g.q.size(), 4u);
  EXPECT_TRUE(std::isnan(g.q[2]));
  EXPECT_FALSE(g.channels);
  f.channels = std::vector<std::string>{"a.rx", "b.rx", "c.rx", "d.rz"};
  auto e = decode_pose(pose_topic(f.stream), encode_pose(f));
  ASSERT_TRUE(std::holds_alternative<PoseFrame>(e));
  EXPECT_EQ(std::get<PoseFrame>(e).channels, f.channels);
}

TEST(Proto, AReusedPoseDecoderGivesWhatAFreshOneGives) {
  // Frames of several streams, with and without names, and bad ones between them: each
  // decodes as it would alone, whatever the decoder held from the one before.
  PoseFrame named = frame();
  named.stream = "named";
  named.channels = std::vector<std::string>{"a.rx", "b.ry", "c.rz", "a-much-longer-channel-name.rx"};
  PoseFrame other = frame();
  other.stream = "other";
  other.seq = 7;
  other.q = {3.0, 4.0};
  const std::vector<std::uint8_t> not_msgpack = {0xc1, 0x00};
  PoseDecoder decoder;
  for (int round = 0; round < 3; ++round)
    for (const PoseFrame* f : {&named, &other, &named, &named}) {
      const auto payload = encode_pose(*f);
      ASSERT_FALSE(decoder.decode(pose_topic(f->stream), payload).has_value());
      const auto alone = decode_pose(pose_topic(f->stream), payload);
      ASSERT_TRUE(std::holds_alternative<PoseFrame>(alone));
      const PoseFrame& a = std::get<PoseFrame>(alone);
      const PoseFrame& d = decoder.frame();
      EXPECT_EQ(d.stream, a.stream);
      EXPECT_EQ(d.seq, a.seq);
      EXPECT_EQ(d.t, a.t);
      ASSERT_EQ(d.q.size(), a.q.size());
      for (std::size_t i = 0; i < d.q.size(); ++i)
        EXPECT_TRUE(d.q[i] == a.q[i] || (std::isnan(d.q[i]) && std::isnan(a.q[i])));
      EXPECT_EQ(d.channels, a.channels);
      EXPECT_EQ(d.channels.has_value(), f->channels.has_value());
      const auto rejected = decoder.decode("pose/x", not_msgpack);
      ASSERT_TRUE(rejected.has_value());
      EXPECT_EQ(rejected->reason, DecodeError::kNotMsgpack);
    }
}

TEST(Proto, EveryBadInputOfTheProtocolIsRejectedWithItsReason) {
  const std::string topic = "pose/s1";
  auto base = [](msgpack::packer<msgpack::sbuffer>& pk, bool v = true, bool stream = true, bool seq = true, bool t = true,
                 bool q = true) {
    if (v) pk.pack(std::string("v")), pk.pack(1);
    if (stream) pk.pack(std::string("stream")), pk.pack(std::string("s1"));
    if (seq) pk.pack(std::string("seq")), pk.pack(7u);
    if (t) pk.pack(std::string("t")), pk.pack(1.5);
    if (q) pk.pack(std::string("q")), pk.pack(std::vector<double>{1.0, 2.0});
  };
  // A good one first, with an unknown key that must be ignored.
  const auto good = build(6, [&](auto& pk) {
    base(pk);
    pk.pack(std::string("extra")), pk.pack(std::string("ignored"));
  });
  ASSERT_TRUE(std::holds_alternative<PoseFrame>(decode_pose(topic, good)));

  expect_rejected(decode_pose(topic, std::vector<std::uint8_t>{0xc1, 0x00}), DecodeError::kNotMsgpack);
  expect_rejected(decode_pose(topic, std::vector<std::uint8_t>(good.begin(), good.end() - 3)), DecodeError::kTruncated);
  auto trailing = good;
  trailing.push_back(0x01);
  expect_rejected(decode_pose(topic, trailing), DecodeError::kNotMsgpack, "after the message");
  expect_rejected(decode_pose(topic, std::vector<std::uint8_t>{0x92, 0x01, 0x02}), DecodeError::kNotAMap);
  for (int missing = 0; missing < 5; ++missing) {
    const auto p = build(4, [&](auto& pk) { base(pk, missing != 0, missing != 1, missing != 2, missing != 3, missing != 4); });
    expect_rejected(decode_pose(topic, p), DecodeError::kMissingKey, "missing key");
  }
  const auto float_seq = build(5, [&](auto& pk) {
    base(pk, true, true, false);
    pk.pack(std::string("seq")), pk.pack_double(7.5);
  });
  expect_rejected(decode_pose(topic, float_seq), DecodeError::kWrongType, "'seq'");
  const auto negative_seq = build(5, [&](auto& pk) {
    base(pk, true, true, false);
    pk.pack(std::string("seq")), pk.pack(-3);
  });
  expect_rejected(decode_pose(topic, negative_seq), DecodeError::kWrongType, "negative");
  const auto v2 = build(5, [&](auto& pk) {
    base(pk, false);
    pk.pack(std::string("v")), pk.pack(2);
  });
  expect_rejected(decode_pose(topic, v2), DecodeError::kUnknownVersion);
  for (const std::string& bad : {std::string("has space"), std::string(""), std::string(65, 'a'), std::string("a/b")}) {
    const auto p = build(5, [&](auto& pk) {
      base(pk, true, false);
      pk.pack(std::string("stream")), pk.pack(bad);
    });
    expect_rejected(decode_pose("pose/" + bad, p), DecodeError::kInvalidStream);
  }
  expect_rejected(decode_pose("pose/other", good), DecodeError::kTopicMismatch);
  expect_rejected(decode_pose("forecast/s1", good), DecodeError::kTopicMismatch);
  const auto inf_q = build(5, [&](auto& pk) {
    base(pk, true, true, true, true, false);
    pk.pack(std::string("q")), pk.pack(std::vector<double>{1.0, std::numeric_limits<double>::infinity()});
  });
  expect_rejected(decode_pose(topic, inf_q), DecodeError::kNonFinite, "q[1]");
  const auto nan_t = build(5, [&](auto& pk) {
    base(pk, true, true, true, false);
    pk.pack(std::string("t")), pk.pack(std::numeric_limits<double>::quiet_NaN());
  });
  expect_rejected(decode_pose(topic, nan_t), DecodeError::kNonFinite, "'t'");
  const auto string_q = build(5, [&](auto& pk) {
    base(pk, true, true, true, true, false);
    pk.pack(std::string("q")), pk.pack(std::string("1 2"));
  });
  expect_rejected(decode_pose(topic, string_q), DecodeError::kWrongType, "'q'");
  const auto channels = build(6, [&](auto& pk) {
    base(pk);
    pk.pack(std::string("channels")), pk.pack(std::vector<std::string>{"only.one"});
  });
  expect_rejected(decode_pose(topic, channels), DecodeError::kBadValue, "channels");
  // Oversized: rejected before parsing, whatever the bytes.
  expect_rejected(decode_pose(topic, std::vector<std::uint8_t>(10 << 20, 0x00)), DecodeError::kOversized);
  expect_rejected(decode_pose(topic, good, good.size() - 1), DecodeError::kOversized);
}

TEST(Proto, APoseFrameBeyondItsBoundsIsRefusedUnreadAndOneWithinThemIsRead) {
  PoseFrame f;
  f.stream = "s";
  f.q.assign(kMaxPoseValues, 1.0);
  EXPECT_TRUE(std::holds_alternative<PoseFrame>(decode_pose(pose_topic("s"), encode_pose(f))));
  f.q.push_back(1.0);
  const auto big = decode_pose(pose_topic("s"), encode_pose(f));
  ASSERT_TRUE(std::holds_alternative<Rejection>(big));
  EXPECT_EQ(std::get<Rejection>(big).reason, DecodeError::kOversized);
  EXPECT_NE(std::get<Rejection>(big).detail.find("at most 4096 array entries"), std::string::npos)
      << std::get<Rejection>(big).detail;
  // A value nested in q: deeper than a pose frame goes.
  msgpack::sbuffer buf;
  msgpack::packer<msgpack::sbuffer> pk(buf);
  pk.pack_map(5);
  pk.pack("v"), pk.pack(1), pk.pack("stream"), pk.pack("s"), pk.pack("seq"), pk.pack(0), pk.pack("t"),
      pk.pack_double(0.0), pk.pack("q");
  pk.pack_array(1), pk.pack_array(1), pk.pack_array(1), pk.pack(1.0);
  const auto deep = decode_pose(pose_topic("s"), {reinterpret_cast<const std::uint8_t*>(buf.data()),
                                                   reinterpret_cast<const std::uint8_t*>(buf.data()) + buf.size()});
  ASSERT_TRUE(std::holds_alternative<Rejection>(deep));
  EXPECT_EQ(std::get<Rejection>(deep).reason, DecodeError::kOversized);
}

TEST(Proto, RandomBytesNeverCrashAndAreRejected) {
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> byte(0, 255), length(0, 300);
  const auto good = encode_pose(frame());
  for (int i = 0; i < 3000; ++i) {
    std::vector<std::uint8_t> p = good;
    if (i % 2) {  // flip bytes of a valid message
      for (int k = 0; k < 1 + i % 5; ++k) p[static_cast<size_t>(byte(rng)) % p.size()] = static_cast<std::uint8_t>(byte(rng));
    } else {  // pure noise
      p.resize(static_cast<size_t>(length(rng)));
      for (auto& b : p) b = static_cast<std::uint8_t>(byte(rng));
    }
    const auto d = decode_pose(pose_topic(frame().stream), p);
    if (const auto* f = std::get_if<PoseFrame>(&d)) {
      EXPECT_TRUE(valid_name(f->stream));
    }
  }
}

TEST(Proto, ForecastRoundTripAndShapeCheck) {
  ForecastMessage m;
  m.stream = "s1";
  m.seq = 9;
  m.t = 3.25;
  m.dt = 1.0 / 60;
  m.n = 2;
  m.d = 3;
  m.mean = {1, 2, 3, 4, 5, 6};
  m.std = {0.5f, 0.5f, 0.5f, 1, 1, 1};
  m.phase = 1.2;
  m.omega = 6.5;
  m.style = {1200, -30};
  m.status = "tracking";
  auto d = decode_forecast(forecast_topic("s1"), encode_forecast(m));
  ASSERT_TRUE(std::holds_alternative<ForecastMessage>(d)) << std::get<Rejection>(d).detail;
  const auto& g = std::get<ForecastMessage>(d);
  EXPECT_EQ(g.mean, m.mean);
  EXPECT_EQ(g.std, m.std);
  EXPECT_EQ(g.style, m.style);
  EXPECT_EQ(g.status, "tracking");
  EXPECT_EQ(g.n * g.d, 6);
  m.n = 3;  // claims 9 values
  const auto bad = decode_forecast(forecast_topic("s1"), encode_forecast(m));
  ASSERT_TRUE(std::holds_alternative<Rejection>(bad));
  EXPECT_EQ(std::get<Rejection>(bad).reason, DecodeError::kBadValue);
}

TEST(Proto, APoseFramesRootRoundTripsNormalisedAndABadOneIsRefusedByName) {
  PoseFrame f = frame();
  f.root = RootWire{{1.5, 0.95, -2.0}, {0.0, 0.0, 0.70710678, 0.70710678}};
  auto d = decode_pose(pose_topic(f.stream), encode_pose(f));
  ASSERT_TRUE(std::holds_alternative<PoseFrame>(d)) << std::get<Rejection>(d).detail;
  const PoseFrame& g = std::get<PoseFrame>(d);
  ASSERT_TRUE(g.root.has_value());
  EXPECT_EQ(g.root->position_m, f.root->position_m);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(g.root->quat_xyzw[i], f.root->quat_xyzw[i], 1e-8);
  EXPECT_FALSE(std::get<PoseFrame>(decode_pose(pose_topic(f.stream), encode_pose(frame()))).root) << "absent: none";
  f.root->quat_xyzw = {0.0, 0.0, 0.0, 2.0};
  expect_rejected(decode_pose(pose_topic(f.stream), encode_pose(f)), DecodeError::kBadValue, "root.quat_xyzw");
  f.root->position_m[1] = std::numeric_limits<double>::infinity();
  f.root->quat_xyzw = {0.0, 0.0, 0.0, 1.0};
  expect_rejected(decode_pose(pose_topic(f.stream), encode_pose(f)), DecodeError::kNonFinite, "root.position_m");
  const auto short_root = build(6, [](auto& pk) {
    pk.pack("v"), pk.pack(1), pk.pack("stream"), pk.pack("s"), pk.pack("seq"), pk.pack(1), pk.pack("t"), pk.pack(0.5);
    pk.pack("q"), pk.pack(std::vector<double>{1.0});
    pk.pack("root");
    pk.pack_map(2);
    pk.pack("position_m"), pk.pack(std::vector<double>{1.0, 2.0});
    pk.pack("quat_xyzw"), pk.pack(std::vector<double>{0.0, 0.0, 0.0, 1.0});
  });
  expect_rejected(decode_pose("pose/s", short_root), DecodeError::kWrongType, "'root.position_m' must be an array of 3");
}

TEST(Proto, APoseFrameNamesItsSkeletonOrNoneAndABadNameIsRefused) {
  PoseFrame f = frame();
  f.skeleton = "child-7";
  PoseDecoder decoder;
  ASSERT_FALSE(decoder.decode(pose_topic(f.stream), encode_pose(f)));
  ASSERT_TRUE(decoder.frame().skeleton.has_value());
  EXPECT_EQ(*decoder.frame().skeleton, "child-7");
  ASSERT_FALSE(decoder.decode(pose_topic(f.stream), encode_pose(frame())));
  EXPECT_FALSE(decoder.frame().skeleton.has_value()) << "a frame without it names none";
  f.skeleton = "a child";
  expect_rejected(decode_pose(pose_topic(f.stream), encode_pose(f)), DecodeError::kBadValue, "'skeleton' must be 1 to 64");
  f.skeleton = std::string(65, 'x');
  expect_rejected(decode_pose(pose_topic(f.stream), encode_pose(f)), DecodeError::kBadValue, "'skeleton'");
  const auto number = build(6, [](auto& pk) {
    pk.pack("v"), pk.pack(1), pk.pack("stream"), pk.pack("s"), pk.pack("seq"), pk.pack(1), pk.pack("t"), pk.pack(0.5);
    pk.pack("q"), pk.pack(std::vector<double>{1.0});
    pk.pack("skeleton"), pk.pack(3);
  });
  expect_rejected(decode_pose("pose/s", number), DecodeError::kWrongType, "'skeleton' must be a string");
}

TEST(Proto, AForecastsThreeDBlocksRoundTripAndAreOptional) {
  ForecastMessage m;
  m.stream = "s1";
  m.n = 2;
  m.d = 1;
  m.mean = {1, 2};
  m.std = {0.5f, 0.5f};
  m.status = "tracking";
  m.root_position = {0, 1, 2, 3, 4, 5};
  m.root_position_std = {0.1f, 0.1f, 0.1f, 0.2f, 0.2f, 0.2f};
  m.root_heading = {0.5f, 0.6f};
  m.root_heading_std = {0.01f, 0.02f};
  m.p = 2;
  m.position.assign(12, 1.5f);
  m.position_std.assign(12, 0.05f);
  m.position_now = {0, 0.9f, 0, 0.1f, 1.7f, 0};
  auto d = decode_forecast(forecast_topic("s1"), encode_forecast(m));
  ASSERT_TRUE(std::holds_alternative<ForecastMessage>(d)) << std::get<Rejection>(d).detail;
  const auto& g = std::get<ForecastMessage>(d);
  EXPECT_EQ(g.root_position, m.root_position);
  EXPECT_EQ(g.root_heading_std, m.root_heading_std);
  EXPECT_EQ(g.p, 2);
  EXPECT_EQ(g.position, m.position);
  EXPECT_EQ(g.position_std, m.position_std);
  EXPECT_EQ(g.position_now, m.position_now);
  EXPECT_TRUE(g.skeleton.empty()) << "the model's own: no key";
  m.skeleton = "child";
  EXPECT_EQ(std::get<ForecastMessage>(decode_forecast(forecast_topic("s1"), encode_forecast(m))).skeleton, "child");
  // A v1 reader's keys are all there, with their v1 meaning; a message without the blocks
  // decodes with them empty.
  msgpack::object_handle oh;
  const auto bytes = encode_forecast(m);
  msgpack::unpack(oh, reinterpret_cast<const char*>(bytes.data()), bytes.size());
  const auto fields = oh.get().as<std::map<std::string, msgpack::object>>();
  for (const char* key : {"v", "stream", "seq", "t", "dt", "n", "d", "mean", "std", "phase", "omega", "style", "status"})
    EXPECT_TRUE(fields.count(key)) << key;
  ForecastMessage bare = m;
  bare.root_position.clear(), bare.root_position_std.clear(), bare.root_heading.clear(), bare.root_heading_std.clear();
  bare.position.clear(), bare.position_std.clear(), bare.position_now.clear();
  const auto plain = std::get<ForecastMessage>(decode_forecast(forecast_topic("s1"), encode_forecast(bare)));
  EXPECT_TRUE(plain.root_position.empty() && plain.position.empty());
  EXPECT_EQ(plain.p, 0) << "no positions: no p";
  m.position_now.resize(3);  // not p * 3
  const auto bad_now = decode_forecast(forecast_topic("s1"), encode_forecast(m));
  ASSERT_TRUE(std::holds_alternative<Rejection>(bad_now));
  EXPECT_NE(std::get<Rejection>(bad_now).detail.find("'position_now' must hold 6 values"), std::string::npos)
      << std::get<Rejection>(bad_now).detail;
  m.position_now.clear();
  m.position.resize(9);  // not n * p * 3
  const auto bad = decode_forecast(forecast_topic("s1"), encode_forecast(m));
  ASSERT_TRUE(std::holds_alternative<Rejection>(bad));
  EXPECT_NE(std::get<Rejection>(bad).detail.find("'position' must hold 12 values"), std::string::npos)
      << std::get<Rejection>(bad).detail;
}

TEST(Proto, ControlRequests) {
  for (const char* cmd : {"status", "reload"}) {
    const auto d = decode_control(encode_control({cmd, std::nullopt, std::nullopt}));
    ASSERT_TRUE(std::holds_alternative<ControlRequest>(d));
    EXPECT_EQ(std::get<ControlRequest>(d).cmd, cmd);
  }
  const auto reset = decode_control(encode_control({"reset", std::string("s1"), std::nullopt}));
  ASSERT_TRUE(std::holds_alternative<ControlRequest>(reset));
  EXPECT_EQ(std::get<ControlRequest>(reset).stream, "s1");
  const auto no_stream = decode_control(encode_control({"reset", std::nullopt, std::nullopt}));
  ASSERT_TRUE(std::holds_alternative<Rejection>(no_stream));
  EXPECT_EQ(std::get<Rejection>(no_stream).reason, DecodeError::kMissingKey);
  const auto unknown = decode_control(encode_control({"explode", std::nullopt, std::nullopt}));
  ASSERT_TRUE(std::holds_alternative<Rejection>(unknown));
  EXPECT_EQ(std::get<Rejection>(unknown).reason, DecodeError::kBadValue);
}

TEST(Proto, StatusAndControlRepliesRoundTrip) {
  DaemonStatus s;
  s.uptime_s = 12.5;
  s.model = "config/default.pcm";
  s.channels = {"rfemur.rx", "rtibia.rx"};
  s.threads = 2;
  s.frames_in = 100;
  s.forecasts_out = 97;
  s.streams_created = 2;
  s.streams_expired = 1;
  s.dropped = {{"not_msgpack", 2}, {"seq_not_increasing", 1}};
  s.joints = {"root", "lfemur"};
  s.skeletons = {{"child", {"root", "lfemur"}}, {"tall", {"root"}}};
  StreamStatus st;
  st.stream = "walker";
  st.frames = 97;
  st.forecasts = 97;
  st.dropped = 1;
  st.last_seq = 99;
  st.last_t = 1.65;
  st.status = "tracking";
  st.phase = 3.0;
  st.omega = 6.5;
  st.error = "";
  st.channels_never_sent = {"rtibia.rx"};
  s.streams = {st};
  s.recent_drops = {{"studio-1", "channel_mismatch", "channel 'Hips.rz' is not one of the model's", 0.25},
                    {"", "not_msgpack", "payload is not msgpack", 3.5}};
  const auto d = decode_status(encode_status(s));
  ASSERT_TRUE(std::holds_alternative<DaemonStatus>(d)) << std::get<Rejection>(d).detail;
  const DaemonStatus& g = std::get<DaemonStatus>(d);
  EXPECT_EQ(g.frames_in, 100u);
  EXPECT_EQ(g.dropped, s.dropped);
  EXPECT_EQ(g.channels, s.channels);
  EXPECT_EQ(g.joints, s.joints);
  EXPECT_EQ(g.skeletons, s.skeletons);
  ASSERT_EQ(g.streams.size(), 1u);
  EXPECT_EQ(g.streams[0].stream, "walker");
  EXPECT_EQ(g.streams[0].last_seq, 99u);
  EXPECT_DOUBLE_EQ(g.streams[0].omega, 6.5);
  EXPECT_EQ(g.streams[0].channels_never_sent, st.channels_never_sent);
  ASSERT_EQ(g.recent_drops.size(), 2u);
  EXPECT_EQ(g.recent_drops[0].detail, s.recent_drops[0].detail);
  EXPECT_EQ(g.recent_drops[1].reason, "not_msgpack");
  EXPECT_DOUBLE_EQ(g.recent_drops[1].age_s, 3.5);

  ControlReply ok;
  ok.status = s;
  const auto r = decode_control_reply(encode_control_reply(ok));
  ASSERT_TRUE(std::holds_alternative<ControlReply>(r)) << std::get<Rejection>(r).detail;
  EXPECT_TRUE(std::get<ControlReply>(r).ok);
  ASSERT_TRUE(std::get<ControlReply>(r).status);
  EXPECT_EQ(std::get<ControlReply>(r).status->streams.size(), 1u);

  ControlReply failed;
  failed.ok = false;
  failed.error = "model.pcm: checksum mismatch";
  const auto f = decode_control_reply(encode_control_reply(failed));
  ASSERT_TRUE(std::holds_alternative<ControlReply>(f));
  EXPECT_FALSE(std::get<ControlReply>(f).ok);
  EXPECT_EQ(std::get<ControlReply>(f).error, failed.error);
  EXPECT_FALSE(std::get<ControlReply>(f).status);
}

TEST(Proto, ForecastViewEncodesLikeTheMessageAndReusesItsBuffer) {
  ForecastMessage m;
  m.stream = "s1";
  m.seq = 3;
  m.t = 0.05;
  m.dt = 1.0 / 60.0;
  m.n = 2;
  m.d = 2;
  m.mean = {1.f, 2.f, 3.f, 4.f};
  m.std = {0.5f, 0.5f, 0.6f, 0.6f};
  m.style = {1.0, 0.2};
  m.status = "tracking";
  std::vector<std::uint8_t> out(1000, 0xff);
  const auto* data = out.data();
  m.observed = {1.5, std::numeric_limits<double>::quiet_NaN()};
  encode_forecast(ForecastView{m.stream, m.seq, m.t, m.dt, m.n, m.d, m.mean, m.std, m.phase, m.omega,
                               m.style, m.status, m.observed, {}, {}, {}, {}, 0, {}, {}, {}},
                  out);
  EXPECT_EQ(out, encode_forecast(m));
  EXPECT_EQ(out.data(), data) << "a warm buffer must not reallocate";
  const auto back = decode_forecast(forecast_topic("s1"), out);
  ASSERT_TRUE(std::holds_alternative<ForecastMessage>(back));
  ASSERT_EQ(std::get<ForecastMessage>(back).observed.size(), 2u);
  EXPECT_EQ(std::get<ForecastMessage>(back).observed[0], 1.5);
  EXPECT_TRUE(std::isnan(std::get<ForecastMessage>(back).observed[1]));
}

TEST(Proto, ReasonNamesAreStable) {
  EXPECT_STREQ(to_string(DecodeError::kNotMsgpack), "not_msgpack");
  EXPECT_STREQ(to_string(DecodeError::kOversized), "oversized");
  EXPECT_STREQ(to_string(DecodeError::kTopicMismatch), "topic_mismatch");
}

}  // namespace
}  // namespace phasecast::proto

namespace phasecast::proto {
namespace {

// A container header claims its entries before they are read: a claim the payload cannot
// hold (an entry takes at least a byte) is refused as truncated, before msgpack sizes it.
TEST(Proto, AHeaderClaimingMoreThanThePayloadHoldsIsRefusedUnsized) {
  const std::vector<std::uint8_t> array32 = {0xdd, 0x00, 0x40, 0x00, 0x00};  // 4,194,304 entries, none there
  const std::vector<std::uint8_t> map32 = {0xdf, 0x00, 0x00, 0x04, 0x00};    // 1024 pairs
  const std::vector<std::uint8_t> str32 = {0xdb, 0x00, 0x00, 0x10, 0x00, 'a'};
  for (const auto& payload : {array32, map32, str32}) {
    for (const Rejection& decoded : {std::get<Rejection>(decode_control(payload)),
                                     std::get<Rejection>(decode_status(payload))}) {
      EXPECT_EQ(decoded.reason, DecodeError::kTruncated) << decoded.detail;
      // A string is sized only once its bytes are there (msgpack waits for them first).
      if (payload != str32) {
        EXPECT_NE(decoded.detail.find("-byte payload holds"), std::string::npos) << decoded.detail;
      }
    }
  }
  // Within a payload that could hold it, the message's own limit still applies.
  std::vector<std::uint8_t> many_keys = {0xde, 0x04, 0x01};  // map16 of 1025 pairs
  many_keys.resize(3 + 2 * 1025, 0xc0);
  EXPECT_EQ(std::get<Rejection>(decode_status(many_keys)).reason, DecodeError::kOversized);
}

}  // namespace
}  // namespace phasecast::proto
