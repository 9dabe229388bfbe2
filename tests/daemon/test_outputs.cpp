// What a forecast carries (forecast.outputs, forecast.steps): the root's path and every
// joint's position from a stream that sends its root, in as few steps as configured, and
// the sizes of each profile.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "config.h"
#include "phasecast/error.h"
#include "phasecast/root_motion.h"
#include "streams.h"

namespace phasecast::daemon::outputs_test {
namespace {

const std::filesystem::path kModel = std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm";

DaemonConfig with_outputs(std::vector<std::string> outputs, int steps = 0) {
  DaemonConfig c;
  c.outputs = std::move(outputs);
  c.steps = steps;
  c.validate();
  return c;
}

/// Frame i of a walk drawn from the model's mean cycle (1 s), its body root going along +Z
/// at 1.3 m/s, 0.95 m high, facing +Z (the model's own root axes).
proto::PoseFrame walk_frame(const Model& m, std::uint64_t i, bool with_root = true) {
  proto::PoseFrame f;
  f.stream = "w";
  f.seq = i;
  f.t = static_cast<double>(i) / m.rate_hz;
  const Eigen::VectorXd y = m.mean(std::fmod(2 * std::numbers::pi * f.t, 2 * std::numbers::pi), m.mean_style);
  f.q.assign(y.data(), y.data() + y.size());
  if (!with_root) return f;
  const Eigen::Quaterniond q(root_orientation(m.root_motion->frame, 0.0, 0.0, 0.0));
  f.root = proto::RootWire{{0.0, 0.95, 1.3 * f.t}, {q.x(), q.y(), q.z(), q.w()}};
  return f;
}

struct Published {
  Outcome outcome;
  proto::ForecastMessage message;
  std::size_t bytes = 0;
};

Published feed(StreamTable& table, const proto::PoseFrame& f) {
  Published p;
  std::string topic;
  std::vector<std::uint8_t> payload;
  p.outcome = table.handle(proto::pose_topic(f.stream), proto::encode_pose(f), 2, Clock::now(), topic, payload);
  p.bytes = payload.size();
  if (!p.outcome.published) return p;
  auto d = proto::decode_forecast(topic, payload);
  EXPECT_TRUE(std::holds_alternative<proto::ForecastMessage>(d)) << std::get<proto::Rejection>(d).detail;
  if (auto* m = std::get_if<proto::ForecastMessage>(&d)) p.message = *m;
  return p;
}

TEST(DaemonOutputs, AStreamThatSendsItsRootGetsItsPathAndEveryJointInMetres) {
  const auto model = ServingModel::load(kModel, with_outputs({"angles", "root", "positions", "positions_std"}));
  ASSERT_FALSE(model->outputs.joints.empty());
  StreamTable table(model, DaemonConfig{});
  Published last;
  for (std::uint64_t i = 0; i < 180; ++i) {
    last = feed(table, walk_frame(*model->model, i));
    ASSERT_TRUE(last.outcome.published) << last.outcome.detail;
  }
  const proto::ForecastMessage& m = last.message;
  const auto P = model->outputs.joints.size();
  ASSERT_EQ(m.n, 30);
  EXPECT_EQ(m.d, 56);
  EXPECT_EQ(static_cast<std::size_t>(m.p), P);
  ASSERT_EQ(m.root_position.size(), 90u);
  ASSERT_EQ(m.position.size(), 90 * P);
  ASSERT_EQ(m.position_std.size(), 90 * P);
  // 0.5 s ahead the root is 0.65 m further along +Z, at about its height, facing +Z.
  const double t = m.t;
  EXPECT_NEAR(m.root_position[3 * 29 + 2], 1.3 * (t + 0.5), 0.05);
  EXPECT_NEAR(m.root_position[3 * 29 + 0], 0.0, 0.05);
  EXPECT_NEAR(m.root_position[3 * 29 + 1], 0.95, 0.05);
  EXPECT_NEAR(std::remainder(m.root_heading[29], 2 * std::numbers::pi), 0.0, 0.1);
  // Joint 0 is the body root; every joint is within a body's reach of it, and the std grows.
  for (std::size_t j = 0; j < P; ++j) {
    const Eigen::Vector3f x(&m.position[3 * (29 * P + j)]);
    EXPECT_LT((x - Eigen::Vector3f(&m.root_position[3 * 29])).norm(), 1.2f) << model->outputs.joints[j];
    EXPECT_GT(m.position_std[3 * (29 * P + j)], m.position_std[3 * j]) << model->outputs.joints[j];
  }
  EXPECT_FLOAT_EQ(m.position[3 * 29 * P + 2], m.root_position[3 * 29 + 2]);
  proto::DaemonStatus status;
  table.snapshot(Clock::now(), status);
  EXPECT_EQ(status.streams.size(), 1u);
}

TEST(DaemonOutputs, FewerStepsOverTheSameHorizonAndOnlyWhatIsAskedFor) {
  const auto model = ServingModel::load(kModel, with_outputs({"positions"}, 5));
  StreamTable table(model, DaemonConfig{});
  Published last;
  for (std::uint64_t i = 0; i < 120; ++i) last = feed(table, walk_frame(*model->model, i));
  ASSERT_TRUE(last.outcome.published) << last.outcome.detail;
  const proto::ForecastMessage& m = last.message;
  EXPECT_EQ(m.n, 5);
  EXPECT_NEAR(m.dt, 0.1, 1e-12);
  EXPECT_EQ(m.d, 0) << "no angles";
  EXPECT_TRUE(m.mean.empty() && m.std.empty() && m.observed.empty());
  EXPECT_TRUE(m.root_position.empty() && m.position_std.empty());
  EXPECT_EQ(m.position.size(), 15u * model->outputs.joints.size());
  EXPECT_LT(last.bytes, 4096u) << "a planner's message of a few KB";
  EXPECT_LE(last.bytes, model->forecast_bytes);
  // The 5 steps are the full forecast's steps 6, 12, ... 30 (the root's path is integrated at
  // the model's rate either way; the carried residual's decay is read per step, so they
  // agree to a fraction of a millimetre, not exactly).
  const auto full = ServingModel::load(kModel, with_outputs({"positions"}));
  StreamTable reference(full, DaemonConfig{});
  Published every;
  for (std::uint64_t i = 0; i < 120; ++i) every = feed(reference, walk_frame(*full->model, i));
  const auto P = full->outputs.joints.size();
  for (int k = 0; k < 5; ++k)
    for (std::size_t c = 0; c < 3 * P; ++c)
      ASSERT_NEAR(m.position[static_cast<std::size_t>(k) * 3 * P + c],
                  every.message.position[static_cast<std::size_t>(6 * k + 5) * 3 * P + c], 2e-4)
          << "step " << k << " value " << c;
}

TEST(DaemonOutputs, AFrameWithoutRootIsPlacedAtTheOriginAndABadRootIsRefusedByName) {
  const auto model = ServingModel::load(kModel, with_outputs({"angles", "root"}));
  StreamTable table(model, DaemonConfig{});
  Published last;
  for (std::uint64_t i = 0; i < 60; ++i) last = feed(table, walk_frame(*model->model, i, false));
  ASSERT_TRUE(last.outcome.published);
  EXPECT_NEAR(last.message.root_position[2], 0.0, 0.1) << "the body frame: the root at the origin now";
  proto::PoseFrame bad = walk_frame(*model->model, 60);
  bad.root->quat_xyzw = {0.0, 0.0, 0.0, 0.5};
  const Published refused = feed(table, bad);
  EXPECT_FALSE(refused.outcome.published);
  EXPECT_EQ(refused.outcome.reason, Drop::kBadValue);
  EXPECT_NE(refused.outcome.detail.find("root.quat_xyzw"), std::string::npos) << refused.outcome.detail;
  EXPECT_TRUE(feed(table, walk_frame(*model->model, 60)).outcome.published) << "the stream goes on";
}

TEST(DaemonOutputs, StepsThatDoNotDivideTheHorizonOrAnUnknownOutputAreConfigurationErrors) {
  try {
    ServingModel::load(kModel, with_outputs({"angles"}, 7));
    FAIL() << "7 steps over 30 frames";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("forecast.steps = 7 does not divide the horizon's 30 frames"),
              std::string::npos)
        << e.what();
  }
  DaemonConfig c;
  c.outputs = {"angles", "skeletons"};
  try {
    c.validate();
    FAIL() << "an unknown output";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'skeletons'"), std::string::npos) << e.what();
  }
}

TEST(DaemonOutputs, EachProfilesSizeIsWhatTheProtocolSays) {
  struct Profile {
    const char* name;
    std::vector<std::string> outputs;
    int steps;
  };
  const Profile profiles[] = {{"angles (v1)", {"angles"}, 0},
                              {"angles + root (default)", {"angles", "root"}, 0},
                              {"everything", {"angles", "root", "positions", "positions_std"}, 0},
                              {"positions + std", {"positions", "positions_std"}, 0},
                              {"positions, 5 steps", {"positions"}, 5},
                              {"root + positions + std, 5 steps", {"root", "positions", "positions_std"}, 5}};
  for (const Profile& p : profiles) {
    const auto model = ServingModel::load(kModel, with_outputs(p.outputs, p.steps));
    StreamTable table(model, DaemonConfig{});
    Published last;
    for (std::uint64_t i = 0; i < 3; ++i) last = feed(table, walk_frame(*model->model, i));
    ASSERT_TRUE(last.outcome.published);
    std::printf("%-34s %6zu bytes (stream id of 1 character; %zu at most)\n", p.name, last.bytes, model->forecast_bytes);
    EXPECT_LE(last.bytes, model->forecast_bytes);
    EXPECT_GT(last.bytes + 64, model->forecast_bytes) << "the bound is a 64-character id's";
  }
}

}  // namespace
}  // namespace phasecast::daemon::outputs_test
