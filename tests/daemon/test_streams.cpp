// The daemon's per-stream logic and configuration, without sockets.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <functional>
#include <limits>
#include <msgpack.hpp>
#include <numbers>
#include <random>
#include <set>

#include "config.h"
#include "phasecast/estimator/settings.h"
#include "phasecast/error.h"
#include "streams.h"

namespace phasecast::daemon {
namespace {

const std::filesystem::path kModel =
    std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm";

std::shared_ptr<const ServingModel> serving() {
  static const auto m = ServingModel::load(kModel, DaemonConfig{});
  return m;
}

/// A walk drawn from the model itself: frame i of a 1 s cycle, in model order.
proto::PoseFrame walk_frame(const std::string& stream, std::uint64_t i, double phase0 = 0.0) {
  const Model& m = *serving()->model;
  proto::PoseFrame f;
  f.stream = stream;
  f.seq = i;
  f.t = static_cast<double>(i) / m.rate_hz;
  const Eigen::VectorXd y =
      m.mean(std::fmod(phase0 + 2 * std::numbers::pi * f.t, 2 * std::numbers::pi), m.mean_style);
  f.q.assign(y.data(), y.data() + y.size());
  return f;
}

struct Result {
  Outcome outcome;
  std::string topic;
  std::vector<std::uint8_t> payload;
};

Result feed(StreamTable& table, std::string_view topic, const std::vector<std::uint8_t>& payload,
            std::size_t parts = 2) {
  Result r;
  r.outcome = table.handle(topic, payload, parts, Clock::now(), r.topic, r.payload);
  return r;
}

Result feed(StreamTable& table, const proto::PoseFrame& f) {
  return feed(table, proto::pose_topic(f.stream), proto::encode_pose(f));
}

proto::ForecastMessage forecast_of(const Result& r) {
  auto d = proto::decode_forecast(r.topic, r.payload);
  EXPECT_TRUE(std::holds_alternative<proto::ForecastMessage>(d));
  return std::get<proto::ForecastMessage>(d);
}

TEST(DaemonStreams, EveryAcceptedFrameGivesAForecastOfTheConfiguredShape) {
  StreamTable table(serving(), DaemonConfig{});
  for (std::uint64_t i = 0; i < 90; ++i) {
    const Result r = feed(table, walk_frame("w", i));
    ASSERT_TRUE(r.outcome.published) << r.outcome.detail;
    const auto m = forecast_of(r);
    EXPECT_EQ(r.topic, "forecast/w");
    EXPECT_EQ(m.seq, i);
    EXPECT_EQ(m.n, 30);
    EXPECT_EQ(m.d, 56);
    EXPECT_NEAR(m.dt, 1.0 / 60.0, 1e-12);
    EXPECT_EQ(m.observed.size(), 56u);
    EXPECT_GE(m.phase, 0.0);
    EXPECT_LT(m.phase, 2 * std::numbers::pi);
    if (i == 89) {
      EXPECT_EQ(m.status, "tracking");
      EXPECT_NEAR(m.omega, 2 * std::numbers::pi, 0.6);  // the 1 s cycle of walk_frame
    }
  }
  EXPECT_EQ(table.size(), 1u);
}

TEST(DaemonStreams, BadMessagesAreDroppedByReasonAndLeaveTheStreamUntouched) {
  StreamTable clean(serving(), DaemonConfig{});
  StreamTable dirty(serving(), DaemonConfig{});
  const auto inf = std::numeric_limits<double>::infinity();
  std::map<Drop, int> expected;
  auto bad = [&](Drop reason, const Result& r) {
    EXPECT_FALSE(r.outcome.published) << to_string(reason);
    EXPECT_EQ(r.outcome.reason, reason) << to_string(r.outcome.reason) << ": " << r.outcome.detail;
    ++expected[reason];
  };
  for (std::uint64_t i = 0; i < 40; ++i) {
    const proto::PoseFrame f = walk_frame("w", i);
    const Result a = feed(clean, f);
    const Result b = feed(dirty, f);
    ASSERT_TRUE(a.outcome.published && b.outcome.published);
    ASSERT_EQ(a.payload, b.payload)
        << "frame " << i << ": a bad message changed the stream's forecasts";
    if (i != 20) continue;
    // Every bad input of docs/protocol.md, between two good frames.
    const auto good = proto::encode_pose(f);
    bad(Drop::kNotMsgpack, feed(dirty, "pose/w", {0xc1, 0x00, 0x01}));
    bad(Drop::kTruncated,
        feed(dirty, "pose/w", std::vector<std::uint8_t>(good.begin(), good.end() - 5)));
    bad(Drop::kNotAMap, feed(dirty, "pose/w", {0x93, 0x01, 0x02, 0x03}));
    bad(Drop::kWrongFrameCount, feed(dirty, "pose/w", good, 1));
    bad(Drop::kWrongFrameCount, feed(dirty, "pose/w", good, 3));
    bad(Drop::kOversized, feed(dirty, "pose/w", std::vector<std::uint8_t>((1 << 20) + 1, 0x00)));
    bad(Drop::kTopicMismatch, feed(dirty, "pose/other", good));
    proto::PoseFrame g = walk_frame("w", 21);
    g.q.pop_back();
    bad(Drop::kWrongChannelCount, feed(dirty, g));
    g = walk_frame("w", 21);
    g.q[3] = inf;
    bad(Drop::kNonFinite, feed(dirty, g));
    g = walk_frame("w", 21);
    g.t = std::numeric_limits<double>::quiet_NaN();
    bad(Drop::kNonFinite, feed(dirty, g));
    g = walk_frame("w", 21);
    g.t = f.t;  // t not increasing
    bad(Drop::kTimeNotIncreasing, feed(dirty, g));
    g = walk_frame("w", 20);  // seq repeated
    g.t += 0.001;
    bad(Drop::kSeqNotIncreasing, feed(dirty, g));
    g = walk_frame("w", 21);
    g.channels = serving()->model->channels;
    (*g.channels)[5] = "tail.rx";
    bad(Drop::kChannelMismatch, feed(dirty, g));
    // Wrong types and versions, built by hand: a pose map with version v on stream id,
    // whose seq is packed by `seq` (no seq key at all when it is empty).
    using Packer = msgpack::packer<msgpack::sbuffer>;
    const std::vector<double> q(56, 0.0);
    auto pose_map = [&](int v, const std::string& id, const std::function<void(Packer&)>& seq) {
      msgpack::sbuffer buf;
      Packer pk(buf);
      pk.pack_map(seq ? 5 : 4);
      pk.pack("v"), pk.pack(v), pk.pack("stream"), pk.pack(id);
      if (seq) pk.pack("seq"), seq(pk);
      pk.pack("t"), pk.pack_double(0.5), pk.pack("q"), pk.pack(q);
      const auto* data = reinterpret_cast<const std::uint8_t*>(buf.data());
      return std::vector<std::uint8_t>(data, data + buf.size());
    };
    auto seq_21 = [](Packer& pk) { pk.pack(21); };
    bad(Drop::kWrongType,
        feed(dirty, "pose/w", pose_map(1, "w", [](Packer& pk) { pk.pack_double(21.5); })));
    bad(Drop::kWrongType, feed(dirty, "pose/w", pose_map(1, "w", [](Packer& pk) { pk.pack(-3); })));
    bad(Drop::kUnknownVersion, feed(dirty, "pose/w", pose_map(2, "w", seq_21)));
    bad(Drop::kMissingKey, feed(dirty, "pose/w", pose_map(1, "w", nullptr)));
    bad(Drop::kInvalidStream, feed(dirty, "pose/bad id", pose_map(1, "bad id", seq_21)));
  }
  for (const auto& [reason, n] : expected)
    EXPECT_EQ(dirty.drops()[static_cast<int>(reason)], static_cast<std::uint64_t>(n))
        << to_string(reason);
  EXPECT_EQ(dirty.size(), 1u) << "no bad message may create a stream";
  proto::DaemonStatus st;
  dirty.snapshot(Clock::now(), st);
  ASSERT_EQ(st.streams.size(), 1u);
  EXPECT_EQ(st.streams[0].frames, 40u);
  EXPECT_GT(st.streams[0].dropped, 10u);
  // Two bad messages name no known stream (pose/other, pose/bad id): counted in the totals only.
  EXPECT_EQ(st.frames_in, 40u + st.streams[0].dropped + 2);
}

TEST(DaemonStreams, RandomlyCorruptedMessagesNeverCrashOrTouchAnotherStream) {
  StreamTable clean(serving(), DaemonConfig{});
  StreamTable dirty(serving(), DaemonConfig{});
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uint64_t published = 0;
  for (std::uint64_t i = 0; i < 60; ++i) {
    const proto::PoseFrame f = walk_frame("w", i);
    const Result a = feed(clean, f);
    // Between two good frames of "w", 20 corrupted frames of stream "x": bytes flipped,
    // inserted, cut; whatever they decode to, "w" must not notice.
    proto::PoseFrame g = walk_frame("x", i, 1.0);
    if (i % 3 == 0) g.channels = serving()->model->channels;
    const auto good = proto::encode_pose(g);
    for (int k = 0; k < 20; ++k) {
      std::vector<std::uint8_t> bad = good;
      const int edits = 1 + k % 4;
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = static_cast<std::size_t>(rng() % bad.size());
        switch (rng() % 3) {
          case 0:
            bad[at] = static_cast<std::uint8_t>(byte(rng));
            break;
          case 1:
            bad.insert(bad.begin() + static_cast<std::ptrdiff_t>(at),
                       static_cast<std::uint8_t>(byte(rng)));
            break;
          default:
            bad.resize(std::max<std::size_t>(1, at));
            break;
        }
      }
      published += feed(dirty, "pose/x", bad).outcome.published ? 1 : 0;
    }
    const Result b = feed(dirty, f);
    ASSERT_TRUE(b.outcome.published);
    ASSERT_EQ(a.payload, b.payload) << "frame " << i;
  }
  proto::DaemonStatus st;
  dirty.snapshot(Clock::now(), st);
  EXPECT_EQ(st.frames_in, 60u * 21u);
  EXPECT_EQ(st.forecasts_out, 60u + published);
  std::uint64_t dropped = 0;
  for (const auto& [reason, n] : st.dropped) dropped += n;
  EXPECT_EQ(dropped, 60u * 20u - published)
      << "every message is either published or dropped with a reason";
}

TEST(DaemonStreams, ChannelsAreMatchedByNameInAnyOrder) {
  StreamTable by_order(serving(), DaemonConfig{});
  StreamTable by_name(serving(), DaemonConfig{});
  const auto& names = serving()->model->channels;
  std::vector<std::size_t> perm(names.size());
  for (std::size_t i = 0; i < perm.size(); ++i)
    perm[i] = (i * 17 + 5) % perm.size();  // 17 is prime to 56
  for (std::uint64_t i = 0; i < 30; ++i) {
    proto::PoseFrame f = walk_frame("w", i);
    const Result a = feed(by_order, f);
    proto::PoseFrame g = f;
    g.channels.emplace();
    for (std::size_t k = 0; k < perm.size(); ++k) {
      g.q[k] = f.q[perm[k]];
      g.channels->push_back(names[perm[k]]);
    }
    const Result b = feed(by_name, g);
    ASSERT_TRUE(b.outcome.published) << b.outcome.detail;
    ASSERT_EQ(a.payload, b.payload);
  }
  for (auto [what, channels] : {std::pair{"unknown", std::vector<std::string>{names[0], "rpinky.rx"}},
                                 std::pair{"twice", std::vector<std::string>{names[0], names[1], names[0]}},
                                 std::pair{"none", std::vector<std::string>{}}}) {
    proto::PoseFrame bad = walk_frame("w", 30);
    bad.q.resize(channels.size());
    bad.channels = channels;
    const Result r = feed(by_name, bad);
    EXPECT_EQ(r.outcome.reason, Drop::kChannelMismatch) << what;
  }
}

TEST(DaemonStreams, AFrameNamingSomeChannelsLeavesTheRestUnobserved) {
  StreamTable with_nan(serving(), DaemonConfig{});
  StreamTable partial(serving(), DaemonConfig{});
  const auto& names = serving()->model->channels;
  // A source without fingers or toes: the channels of hands, fingers, thumbs and toes left out.
  auto left_out = [](const std::string& n) {
    return n.find("hand") != std::string::npos || n.find("finger") != std::string::npos ||
           n.find("thumb") != std::string::npos || n.find("toes") != std::string::npos;
  };
  std::vector<std::string> expected_unsent;
  for (const auto& n : names)
    if (left_out(n)) expected_unsent.push_back(n);
  ASSERT_FALSE(expected_unsent.empty());
  for (std::uint64_t i = 0; i < 30; ++i) {
    proto::PoseFrame f = walk_frame("w", i);
    proto::PoseFrame g = f;
    g.channels.emplace();
    g.q.clear();
    for (std::size_t d = 0; d < names.size(); ++d) {
      if (left_out(names[d])) {
        f.q[d] = std::numeric_limits<double>::quiet_NaN();  // what an unobserved channel says by position
      } else {
        g.channels->push_back(names[d]);
        g.q.push_back(f.q[d]);
      }
    }
    const Result a = feed(with_nan, f), b = feed(partial, g);
    ASSERT_TRUE(b.outcome.published) << b.outcome.detail;
    ASSERT_EQ(a.payload, b.payload) << "frame " << i << ": left out is unobserved";
  }
  proto::DaemonStatus status;
  partial.snapshot(Clock::now(), status);
  ASSERT_EQ(status.streams.size(), 1u);
  EXPECT_EQ(status.streams[0].channels_never_sent, expected_unsent);
  proto::DaemonStatus full;
  with_nan.snapshot(Clock::now(), full);
  EXPECT_TRUE(full.streams[0].channels_never_sent.empty()) << "a frame by position sends every channel";
}

TEST(DaemonStreams, StatusKeepsTheLatestDropsWhenNoStreamExists) {
  StreamTable table(serving(), DaemonConfig{});
  for (std::uint64_t i = 0; i < 12; ++i) {
    proto::PoseFrame f = walk_frame("mocap-" + std::to_string(i), i);
    f.channels = std::vector<std::string>(f.q.size(), "Hips.rz");  // another system's names, and twice
    EXPECT_EQ(feed(table, f).outcome.reason, Drop::kChannelMismatch);
  }
  proto::DaemonStatus status;
  table.snapshot(Clock::now(), status);
  EXPECT_TRUE(status.streams.empty()) << "a rejected frame makes no stream";
  ASSERT_EQ(status.recent_drops.size(), proto::DaemonStatus::kRecentDrops);
  EXPECT_EQ(status.recent_drops[0].stream, "mocap-11") << "newest first";
  EXPECT_EQ(status.recent_drops[7].stream, "mocap-4");
  EXPECT_EQ(status.recent_drops[0].reason, "channel_mismatch");
  EXPECT_NE(status.recent_drops[0].detail.find("channel 'Hips.rz' is not one of the model's"), std::string::npos)
      << status.recent_drops[0].detail;
  EXPECT_GE(status.recent_drops[0].age_s, 0.0);
  EXPECT_LT(status.recent_drops[0].age_s, 60.0);
}

TEST(DaemonStreams, ResetForgetsSeqAndTimeAndGivesTheSameForecastsAgain) {
  StreamTable table(serving(), DaemonConfig{});
  std::vector<std::vector<std::uint8_t>> first;
  for (std::uint64_t i = 0; i < 20; ++i)
    first.push_back(feed(table, walk_frame("w", i, 1.0)).payload);
  // Another stream on the same table must not matter either.
  for (std::uint64_t i = 0; i < 20; ++i) feed(table, walk_frame("x", i, 2.5));
  EXPECT_TRUE(table.reset("w"));
  EXPECT_FALSE(table.reset("never-seen"));
  for (std::uint64_t i = 0; i < 20; ++i) {
    const Result r = feed(table, walk_frame("w", i, 1.0));  // seq and t start again at 0
    ASSERT_TRUE(r.outcome.published) << r.outcome.detail;
    EXPECT_EQ(r.payload, first[i]) << "frame " << i;
  }
}

TEST(DaemonStreams, IdleStreamsExpireAndNewModelsRestartStreams) {
  DaemonConfig cfg;
  cfg.idle_timeout_s = 5.0;
  StreamTable table(serving(), cfg);
  std::string topic;
  std::vector<std::uint8_t> out;
  const auto t0 = Clock::now();
  table.handle("pose/a", proto::encode_pose(walk_frame("a", 0)), 2, t0, topic, out);
  table.handle("pose/b", proto::encode_pose(walk_frame("b", 0)), 2, t0 + std::chrono::seconds(4),
               topic, out);
  EXPECT_EQ(table.expire(t0 + std::chrono::seconds(6)), 1);
  EXPECT_EQ(table.size(), 1u);
  table.set_model(serving());
  // The stream carries on (seq/t ordering kept) on a fresh estimator.
  const Outcome again =
      table.handle("pose/b", proto::encode_pose(walk_frame("b", 0)), 2, t0, topic, out);
  EXPECT_EQ(again.reason, Drop::kSeqNotIncreasing);
  const Outcome next =
      table.handle("pose/b", proto::encode_pose(walk_frame("b", 1)), 2, t0, topic, out);
  EXPECT_TRUE(next.published);
  EXPECT_EQ(std::get<proto::ForecastMessage>(proto::decode_forecast(topic, out)).status, "warming");
}

TEST(DaemonStreams, AWalkThatTurnsIntoARunIsFollowedWithinHalfASecond) {
  // The shipped model's own styles, switched abruptly at the same phase: a change that
  // moves mostly the leg channels (the median residual barely rises).
  const Model& m = *serving()->model;
  auto style = [&](const std::string& trial) {
    for (const auto& s : m.training)
      if (s.trial == trial) return s;
    throw Error("no trial " + trial);
  };
  const TrainingStyle walk = style("08_02"), run = style("35_20");
  StreamTable table(serving(), DaemonConfig{});
  const double rate = m.rate_hz, switch_s = 3.0;
  std::vector<Eigen::VectorXd> truth;
  std::vector<proto::ForecastMessage> forecasts;
  double phi = 0.0;
  for (std::uint64_t i = 0; i < 6 * 60; ++i) {
    const double t = static_cast<double>(i) / rate;
    const TrainingStyle& s = t < switch_s ? walk : run;
    if (i > 0)
      phi = std::fmod(phi + 2 * std::numbers::pi / s.period_s / rate, 2 * std::numbers::pi);
    truth.push_back(m.mean(phi, s.style));
    proto::PoseFrame f;
    f.stream = "w";
    f.seq = i;
    f.t = t;
    f.q.assign(truth.back().data(), truth.back().data() + truth.back().size());
    const Result r = feed(table, f);
    ASSERT_TRUE(r.outcome.published);
    forecasts.push_back(forecast_of(r));
  }
  auto horizon_rmse = [&](std::size_t i) {
    const auto& fc = forecasts[i];
    const std::size_t N = static_cast<std::size_t>(fc.n), D = static_cast<std::size_t>(fc.d);
    double sse = 0;
    for (std::size_t c = 0; c < D; ++c)
      sse += std::pow(fc.mean[(N - 1) * D + c] - truth[i + N][c], 2);
    return std::sqrt(sse / static_cast<double>(D));
  };
  for (std::size_t i = 60; i + 30 < 180; ++i)
    EXPECT_LT(horizon_rmse(i), 2.0) << "walk, frame " << i;
  for (std::size_t i = 210; i + 30 < forecasts.size(); ++i)
    EXPECT_LT(horizon_rmse(i), 2.0) << "run, frame " << i;
  EXPECT_NEAR(forecasts.back().omega, 2 * std::numbers::pi / run.period_s, 0.3);
}

TEST(DaemonStreams, StreamLimitRefusesNewStreamsOnly) {
  DaemonConfig cfg;
  cfg.max_streams = 2;
  StreamTable table(serving(), cfg);
  EXPECT_TRUE(feed(table, walk_frame("a", 0)).outcome.published);
  EXPECT_TRUE(feed(table, walk_frame("b", 0)).outcome.published);
  EXPECT_EQ(feed(table, walk_frame("c", 0)).outcome.reason, Drop::kTooManyStreams);
  EXPECT_TRUE(feed(table, walk_frame("a", 1)).outcome.published);
}

TEST(DaemonStreams, TheStreamLimitIsTheDaemonsAcrossItsTablesAndFreedStreamsMakeRoom) {
  DaemonConfig cfg;
  cfg.max_streams = 3;
  auto budget = std::make_shared<StreamBudget>(cfg);
  StreamTable one(serving(), cfg, budget), two(serving(), cfg, budget);  // two workers
  int accepted = 0;
  for (int i = 0; i < 4; ++i) {
    accepted += feed(one, walk_frame(fmt::format("a{}", i), 0)).outcome.published;
    accepted += feed(two, walk_frame(fmt::format("b{}", i), 0)).outcome.published;
  }
  EXPECT_EQ(accepted, 3);
  EXPECT_EQ(budget->used(), 3);
  EXPECT_TRUE(one.reset("a0"));
  proto::PoseFrame bad = walk_frame("c", 0);
  bad.q.pop_back();  // a new stream's first frame refused: it takes no room
  EXPECT_EQ(feed(one, bad).outcome.reason, Drop::kWrongChannelCount);
  EXPECT_EQ(budget->used(), 2);
  EXPECT_TRUE(feed(two, walk_frame("b9", 0)).outcome.published);  // the room the reset freed
  EXPECT_EQ(feed(two, walk_frame("b10", 0)).outcome.reason, Drop::kTooManyStreams);
}

TEST(DaemonStreams, NewStreamsComeNoFasterThanTheCreationRate) {
  DaemonConfig cfg;
  cfg.create_rate_hz = 10.0;
  StreamBudget budget(cfg);
  const auto t0 = Clock::now();
  std::string why;
  int taken = 0;
  for (int i = 0; i < 50; ++i) taken += budget.take(t0, why);
  EXPECT_EQ(taken, 10);  // one second's worth at once
  EXPECT_NE(why.find("faster than 10 per second (streams.create_rate_hz)"), std::string::npos) << why;
  for (int i = 0; i < 50; ++i) taken += budget.take(t0 + std::chrono::milliseconds(500), why);
  EXPECT_EQ(taken, 15);  // and then at the rate
}

TEST(DaemonStreams, ARestartedSourceStartsAfreshAndIsCountedWhileReorderingsAreStillDropped) {
  StreamTable table(serving(), DaemonConfig{});
  for (std::uint64_t i = 0; i < 120; ++i) ASSERT_TRUE(feed(table, walk_frame("s", i)).outcome.published);
  EXPECT_EQ(feed(table, walk_frame("s", 118)).outcome.reason, Drop::kSeqNotIncreasing);  // a late frame
  EXPECT_EQ(feed(table, walk_frame("s", 119)).outcome.reason, Drop::kSeqNotIncreasing);  // a duplicate
  // The source restarts at seq 0 and t 0 without a reset: every frame of it is taken.
  for (std::uint64_t i = 0; i < 30; ++i) {
    const Result r = feed(table, walk_frame("s", i));
    ASSERT_TRUE(r.outcome.published) << i << ": " << r.outcome.detail;
    if (i == 0) {
      EXPECT_EQ(forecast_of(r).status, "warming");  // a fresh estimator
    }
  }
  proto::DaemonStatus st;
  table.snapshot(Clock::now(), st);
  EXPECT_EQ(st.restarts, 1u);
  ASSERT_EQ(st.streams.size(), 1u);
  EXPECT_EQ(st.streams[0].restarts, 1u);
  EXPECT_EQ(st.streams[0].frames, 150u);
}

TEST(DaemonStreams, OneFrameFarAheadIsRefusedWithoutBecomingTheMarkAndSeveralInOrderRestart) {
  StreamTable table(serving(), DaemonConfig{});
  for (std::uint64_t i = 0; i < 10; ++i) ASSERT_TRUE(feed(table, walk_frame("s", i)).outcome.published);
  proto::PoseFrame far = walk_frame("s", 10);
  far.t = 1e300;
  EXPECT_EQ(feed(table, far).outcome.reason, Drop::kImplausibleJump);
  far = walk_frame("s", 11);
  far.seq = std::numeric_limits<std::uint64_t>::max();
  EXPECT_EQ(feed(table, far).outcome.reason, Drop::kImplausibleJump);
  EXPECT_TRUE(feed(table, walk_frame("s", 12)).outcome.published) << "the mark is still seq 9";
  // A clock that really moved ahead by two hours: three frames in order confirm it.
  for (std::uint64_t i = 0; i < 3; ++i) {
    proto::PoseFrame f = walk_frame("s", 13 + i);
    f.t += 7200.0;
    EXPECT_EQ(feed(table, f).outcome.published, i == 2) << i;
  }
  // A source whose clock was reset but whose seq carries on: three frames in order restart it too.
  for (std::uint64_t i = 0; i < 3; ++i) {
    proto::PoseFrame f = walk_frame("s", 100 + i);
    EXPECT_EQ(feed(table, f).outcome.published, i == 2) << i;
  }
  proto::DaemonStatus st;
  table.snapshot(Clock::now(), st);
  EXPECT_EQ(st.restarts, 2u);
  EXPECT_EQ(st.dropped.at("implausible_jump"), 6u);
}

TEST(DaemonStreams, AnglesBeyondTheBoundAreUnobservedAndCountedAndForecastsStayBounded) {
  StreamTable table(serving(), DaemonConfig{});
  for (std::uint64_t i = 0; i < 60; ++i) ASSERT_TRUE(feed(table, walk_frame("s", i)).outcome.published);
  float largest = 0.0f;
  for (std::uint64_t i = 60; i < 70; ++i) {
    proto::PoseFrame f = walk_frame("s", i);
    for (double& q : f.q) q = (i % 2 ? 1.0 : -1.0) * 1e6;
    const Result r = feed(table, f);
    ASSERT_TRUE(r.outcome.published);
    for (float m : forecast_of(r).mean) largest = std::max(largest, std::abs(m));
  }
  EXPECT_LT(largest, 360.0f) << "a forecast of frames that observed nothing is the model's";
  proto::DaemonStatus st;
  table.snapshot(Clock::now(), st);
  EXPECT_EQ(st.values_out_of_range, 10u * serving()->model->channel_count());
}

TEST(DaemonStreams, LanesKeepEachStreamsFramesInOrderAndPutNewLargeOrPiledUpFramesInTheSlowOnes) {
  using Lane = StreamTable::Lane;
  StreamTable table(serving(), DaemonConfig{});
  // A new stream: its lane is the new one, and so are its later frames while its first still waits.
  EXPECT_EQ(table.lane_of("pose/a", 600), Lane::kNew);
  EXPECT_EQ(table.lane_of("pose/a", 600), Lane::kNew);
  ASSERT_TRUE(feed(table, walk_frame("a", 0)).outcome.published);  // the first creates it...
  table.left_lane("pose/a", Lane::kNew);
  EXPECT_EQ(table.lane_of("pose/a", 600), Lane::kNew) << "...but its second has not been handled";
  table.left_lane("pose/a", Lane::kNew);
  table.left_lane("pose/a", Lane::kNew);
  EXPECT_EQ(table.lane_of("pose/a", 600), Lane::kFast);  // an existing stream's small frame
  table.left_lane("pose/a", Lane::kFast);
  // A large frame goes slow, and the small ones after it follow it there.
  EXPECT_EQ(table.lane_of("pose/a", StreamTable::kFastPayloadBytes + 1), Lane::kSlow);
  EXPECT_EQ(table.lane_of("pose/a", 600), Lane::kSlow);
  table.left_lane("pose/a", Lane::kSlow);
  table.left_lane("pose/a", Lane::kSlow);
  // More than kFastPerStream frames of one stream waiting: the rest go slow.
  for (int i = 0; i < StreamTable::kFastPerStream; ++i) EXPECT_EQ(table.lane_of("pose/a", 600), Lane::kFast) << i;
  EXPECT_EQ(table.lane_of("pose/a", 600), Lane::kSlow);
}

TEST(DaemonStreams, AShedFrameIsChargedToItsStreamButNotToTheTotals) {
  StreamTable table(serving(), DaemonConfig{});
  ASSERT_TRUE(feed(table, walk_frame("a", 0)).outcome.published);
  const Outcome o = table.shed("pose/a");
  EXPECT_FALSE(o.published);
  EXPECT_EQ(o.reason, Drop::kOverloaded);
  EXPECT_EQ(o.stream, "a");
  EXPECT_EQ(table.shed("pose/nobody").reason, Drop::kOverloaded)
      << "an unknown stream is not created";
  EXPECT_EQ(table.size(), 1u);
  proto::DaemonStatus st;
  table.snapshot(Clock::now(), st);
  ASSERT_EQ(st.streams.size(), 1u);
  EXPECT_EQ(st.streams[0].dropped, 1u);
  EXPECT_EQ(st.streams[0].error.rfind("overloaded: ", 0), 0u) << st.streams[0].error;
  EXPECT_EQ(st.dropped.count("overloaded"), 0u) << "the receiver counts the totals";
  EXPECT_TRUE(feed(table, walk_frame("a", 1)).outcome.published) << "the stream goes on";
}

TEST(DaemonConfig, TheShippedFileHoldsTheBuiltInDefaults) {
  DaemonConfig from_file;
  load_config_file(std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "phasecastd.toml",
                   from_file);
  DaemonConfig builtin;
  builtin.model_path = default_model_path();
  EXPECT_EQ(std::filesystem::weakly_canonical(from_file.model_path),
            std::filesystem::weakly_canonical(builtin.model_path));
  from_file.model_path = builtin.model_path;
  EXPECT_EQ(from_file.to_toml(), builtin.to_toml());
}

TEST(DaemonConfig, ErrorsNameTheFileLineAndKey) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("phasecast-config-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  auto expect_error = [&](const std::string& text, const std::string& needle) {
    const auto path = dir / "bad.toml";
    std::ofstream(path) << text;
    DaemonConfig c;
    try {
      load_config_file(path, c);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error("[estimator]\nforgetting = 1.5\n", "[estimator] estimator setting forgetting must be in (0, 1], got 1.5");
  expect_error("[estimator]\ngate_level = 0\n", "gate_level must be > 0");
  expect_error("[estimator]\n\nforgeting = 0.9\n", "bad.toml:3: unknown key 'forgeting'");
  expect_error("[streams]\nmax_streams = \"many\"\n",
               "bad.toml:2: streams.max_streams must be an integer");
  expect_error("[nonsense]\n", "unknown section [nonsense]");
  expect_error("[runtime]\nlog_level = \"loud\"\n", "runtime.log_level");
  expect_error("[endpoints]\npose = \"tcp://127.0.0.1:5556\"\n", "three different endpoints");
  expect_error("[forecast\n", "bad.toml:1");
  expect_error("[estimator]\nchange.framez = 5\n", "bad.toml:2: unknown key 'change.framez' in [estimator]");
  expect_error("[estimator.change]\nframes = 2.5\n", "bad.toml:2: estimator.change.frames must be an integer");
  expect_error("[estimator]\nhold.enabled = 1\n", "estimator.hold.enabled must be true or false");
  expect_error("[estimator]\nchange.frames = 0\n", "change.frames must be >= 1, got 0");
  // To the last bit: a 64-bit value that a 32-bit field would truncate (to 1) is refused.
  expect_error("[streams]\nmax_streams = 4294967297\n", "bad.toml:2: streams.max_streams must be at most 2147483647");
  expect_error("[endpoints]\ncontrol = \"tcp://127.0.0.1:99999\"\n", "has a port outside 1-65535");
  expect_error("[endpoints]\ncontrol = \"tcp://127.0.0.1:0\"\n", "has a port outside 1-65535");
  expect_error("[endpoints]\ncontrol = \"tcp://localhost:5557\"\n", "write 127.0.0.1 (or [::1]) for localhost");
  expect_error("[endpoints]\ncontrol = \"udp://127.0.0.1:5557\"\n", "unknown transport");
  expect_error("[runtime]\nstatus_interval_s = 1e-6\n", "runtime.status_interval_s must be in [0.05, 3600] seconds");
  expect_error("[runtime]\nstats_log_interval_s = 0.001\n", "must be 0 (never) or in [1, 86400] seconds");
  expect_error("[zmq]\nsubscriber_queue_bytes = 1000\n", "zmq.subscriber_queue_bytes must be in [64 KiB, 16 GiB]");
  expect_error("[zmq]\nmax_connections = 0\n", "zmq.max_connections must be in [1, 1000000]");
  expect_error("[zmq]\nhandshake_timeout_ms = 0\n", "zmq.handshake_timeout_ms must be in [100, 600000] ms");
  expect_error("[security]\nclients = \"planner.key\"\n", "security.clients needs security.server_key");
  expect_error("[security]\nclients = [\"a.key\", 3]\n", "bad.toml:2: security.clients must be a path or an array of paths");
  expect_error("[security]\nserver_kee = \"d.key_secret\"\n", "unknown key 'server_kee' in [security]");
  expect_error("[skeletons]\n\"a child\" = \"child.asf\"\n", "bad.toml:2: skeletons.a child must be 1 to 64 of");
  expect_error("[skeletons]\nchild = 3\n", "bad.toml:2: skeletons.child must be a file (an ASF or BVH)");
  expect_error("[skeletons]\nactor = { path = \"a.bvh\", unit = 0.01 }\n", "unknown key 'unit' in skeletons.actor");
  expect_error("[skeletons]\nactor = { path = \"a.bvh\", bvh_unit_m = 0 }\n", "skeletons.actor.bvh_unit_m must be a number");
  DaemonConfig any_port;
  any_port.control_endpoint = "tcp://*:*";
  EXPECT_NO_THROW(any_port.validate());
  std::filesystem::remove_all(dir);
}

/// `text` as the config file `dir`/d.toml, read; and what --print-config shows of it read
/// back to the same settings.
DaemonConfig read_and_read_back(const std::filesystem::path& dir, const std::string& text) {
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "d.toml") << text;
  DaemonConfig c;
  load_config_file(dir / "d.toml", c);
  std::ofstream(dir / "again.toml") << c.to_toml();
  DaemonConfig again;
  load_config_file(dir / "again.toml", again);
  EXPECT_EQ(again.to_toml(), c.to_toml());
  return c;
}

TEST(DaemonConfig, SecurityPathsAreTakenRelativeToTheFileAndListsAcceptOneOrMany) {
  const auto dir = std::filesystem::temp_directory_path() / ("phasecast-sec-" + std::to_string(::getpid()));
  const DaemonConfig c = read_and_read_back(dir, "[security]\nserver_key = \"keys/d.key_secret\"\nclients = \"clients\"\n"
                                                 "control_clients = [\"ops/a.key\", \"/etc/b.key\"]\n");
  EXPECT_EQ(c.server_key, dir / "keys" / "d.key_secret");
  ASSERT_EQ(c.clients.size(), 1u);
  EXPECT_EQ(c.clients[0], dir / "clients");
  ASSERT_EQ(c.control_clients.size(), 2u);
  EXPECT_EQ(c.control_clients[0], dir / "ops" / "a.key");
  EXPECT_EQ(c.control_clients[1], std::filesystem::path("/etc/b.key"));
  std::filesystem::remove_all(dir);
}

TEST(DaemonConfig, SkeletonsAreFilesFromTheConfigsDirectoryAndReadBack) {
  const auto dir = std::filesystem::temp_directory_path() / ("phasecast-skel-" + std::to_string(::getpid()));
  const DaemonConfig c = read_and_read_back(dir, "[skeletons]\nchild = \"bones/child.asf\"\n"
                                                 "actor = { path = \"/srv/actor.bvh\", bvh_unit_m = 0.001 }\n");
  ASSERT_EQ(c.skeletons.size(), 2u);
  EXPECT_EQ(c.skeletons.at("child").path, dir / "bones" / "child.asf");
  EXPECT_DOUBLE_EQ(c.skeletons.at("child").bvh_unit_m, 0.01);
  EXPECT_EQ(c.skeletons.at("actor").path, std::filesystem::path("/srv/actor.bvh"));
  EXPECT_DOUBLE_EQ(c.skeletons.at("actor").bvh_unit_m, 0.001);
  std::filesystem::remove_all(dir);
}

TEST(DaemonConfig, TheMetricsPageIsOffUnlessAnAddressAndPortAreGiven) {
  EXPECT_TRUE(DaemonConfig{}.metrics_endpoint.empty());
  const auto dir = std::filesystem::temp_directory_path() / ("phasecast-metrics-" + std::to_string(::getpid()));
  EXPECT_EQ(read_and_read_back(dir, "[metrics]\nendpoint = \"127.0.0.1:9464\"\n").metrics_endpoint, "127.0.0.1:9464");
  EXPECT_EQ(read_and_read_back(dir, "").metrics_endpoint, "");
  for (const auto& [bad, why] : std::vector<std::pair<std::string, std::string>>{
           {"http://127.0.0.1:9464", "with no scheme"},
           {"9464", "needs HOST:PORT"},
           {"localhost:9464", "write 127.0.0.1"},
           {"127.0.0.1:70000", "port outside 1-65535"}}) {
    DaemonConfig c;
    c.metrics_endpoint = bad;
    try {
      c.validate();
      ADD_FAILURE() << bad << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("metrics.endpoint '" + bad + "' "), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  }
  std::filesystem::remove_all(dir);
}

TEST(DaemonConfig, EveryEstimatorSettingCanBeSetAndIsDocumentedInTheShippedFile) {
  std::ifstream in(std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "phasecastd.toml");
  const std::string shipped{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const auto dir = std::filesystem::temp_directory_path() / ("phasecast-est-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (const auto& s : estimator_settings()) {
    EXPECT_NE(shipped.find(std::string("# ") + s.name + " = "), std::string::npos)
        << s.name << " is not documented in config/phasecastd.toml";
    // Set it to a value other than the default preset's, through a file, as a nested table
    // where the name has one: the engine's config must then hold exactly that value.
    const EstimatorConfig preset = EstimatorConfig::preset(Preset::kProduct);
    const std::string value = s.is_bool() ? (s.value_text(preset) == "true" ? "false" : "true")
                              : s.is_int() ? std::to_string(std::stoi(s.value_text(preset)) + 1)
                                           : std::to_string(std::stod(s.value_text(preset)) * 0.5);
    const std::string name = s.name;
    const auto dot = name.find('.');
    const std::string text = dot == std::string::npos
                                 ? "[estimator]\n" + name + " = " + value + "\n"
                                 : "[estimator." + name.substr(0, dot) + "]\n" + name.substr(dot + 1) + " = " + value + "\n";
    std::ofstream(dir / "one.toml") << text;
    DaemonConfig c;
    load_config_file(dir / "one.toml", c);
    const EstimatorConfig e = c.estimator();
    if (s.is_bool() || s.is_int())
      EXPECT_EQ(s.value_text(e), value) << text;
    else
      EXPECT_EQ(std::stod(s.value_text(e)), std::stod(value)) << text;
    EXPECT_NE(s.value_text(e), s.value_text(preset)) << text;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace phasecast::daemon

namespace phasecast::daemon {
TEST(DaemonStreams, EveryCodecReasonMapsToTheDropOfTheSameName) {
  using proto::DecodeError;
  const DecodeError all[] = {DecodeError::kOversized,     DecodeError::kWrongFrameCount, DecodeError::kNotMsgpack,
                             DecodeError::kTruncated,     DecodeError::kNotAMap,         DecodeError::kMissingKey,
                             DecodeError::kWrongType,     DecodeError::kUnknownVersion,  DecodeError::kInvalidStream,
                             DecodeError::kTopicMismatch, DecodeError::kNonFinite,       DecodeError::kBadValue};
  std::set<std::string> names;
  for (DecodeError e : all) {
    const Drop d = drop_of(e);
    EXPECT_NE(d, Drop::kInternal) << proto::to_string(e);
    EXPECT_STREQ(to_string(d), proto::to_string(e));
    names.insert(to_string(d));
  }
  EXPECT_EQ(names.size(), std::size(all));  // no two reasons share a Drop
  for (int i = 0; i < kDropReasons; ++i) EXPECT_STRNE(to_string(static_cast<Drop>(i)), "unknown") << i;
}

}  // namespace phasecast::daemon
