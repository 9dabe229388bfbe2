// What a forecast carries (forecast.outputs, forecast.steps): the root's path and every
// joint's position from a stream that sends its root, in as few steps as configured, and
// the sizes of each profile.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <unistd.h>
#include <numbers>

#include "config.h"
#include "data_support.h"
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
  ASSERT_FALSE(model->skeletons.front().joints.empty());
  StreamTable table(model, DaemonConfig{});
  Published last;
  for (std::uint64_t i = 0; i < 180; ++i) {
    last = feed(table, walk_frame(*model->model, i));
    ASSERT_TRUE(last.outcome.published) << last.outcome.detail;
  }
  const proto::ForecastMessage& m = last.message;
  const auto P = model->skeletons.front().joints.size();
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
  // Joint 0 is the body root; every joint is within a body's reach of it. The std grows
  // over the horizon: the root's, and the body's in all (a joint's own may not: its lever
  // arm to the rotations it hangs from changes with the pose).
  double sd_first_m = 0.0, sd_last_m = 0.0;
  for (std::size_t j = 0; j < P; ++j) {
    const Eigen::Vector3f x(&m.position[3 * (29 * P + j)]);
    EXPECT_LT((x - Eigen::Vector3f(&m.root_position[3 * 29])).norm(), 1.2f) << model->skeletons.front().joints[j];
    sd_first_m += Eigen::Vector3f(&m.position_std[3 * j]).norm();
    sd_last_m += Eigen::Vector3f(&m.position_std[3 * (29 * P + j)]).norm();
  }
  EXPECT_GT(sd_last_m, sd_first_m);
  EXPECT_GT(m.position_std[3 * 29 * P], m.position_std[0]) << "the body root's";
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
  EXPECT_EQ(m.position.size(), 15u * model->skeletons.front().joints.size());
  EXPECT_LT(last.bytes, 4096u) << "a planner's message of a few KB";
  EXPECT_LE(last.bytes, model->forecast_bytes);
  // The 5 steps are the full forecast's steps 6, 12, ... 30 (the root's path is integrated at
  // the model's rate either way; the carried residual's decay is read per step, so they
  // agree to a fraction of a millimetre, not exactly).
  const auto full = ServingModel::load(kModel, with_outputs({"positions"}));
  StreamTable reference(full, DaemonConfig{});
  Published every;
  for (std::uint64_t i = 0; i < 120; ++i) every = feed(reference, walk_frame(*full->model, i));
  const auto P = full->skeletons.front().joints.size();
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

/// A directory of its own for a test's files, removed with it.
struct TempDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("phasecast-outputs-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++));
  TempDir() { std::filesystem::create_directories(path); }
  ~TempDir() { std::filesystem::remove_all(path); }
  static int& counter() {
    static int n = 0;
    return n;
  }
};

TEST(DaemonOutputs, AFrameNamingASkeletonTheDaemonLacksIsRefusedAndNamesWhatItHas) {
  const auto model = ServingModel::load(kModel, with_outputs({"positions"}));
  StreamTable table(model, DaemonConfig{});
  proto::PoseFrame f = walk_frame(*model->model, 0);
  f.skeleton = "child";
  const Published refused = feed(table, f);
  EXPECT_FALSE(refused.outcome.published);
  EXPECT_EQ(refused.outcome.reason, Drop::kUnknownSkeleton);
  EXPECT_NE(refused.outcome.detail.find("skeleton 'child' is not one of the daemon's (it has none: see [skeletons]"),
            std::string::npos)
      << refused.outcome.detail;
  EXPECT_EQ(table.size(), 0u) << "a refused frame creates no stream";
  EXPECT_STREQ(to_string(Drop::kUnknownSkeleton), "unknown_skeleton");
}

TEST(DaemonOutputs, ASkeletonFileThatIsMissingOrOfAnotherConventionIsAnErrorAtLoad) {
  TempDir dir;
  DaemonConfig c = with_outputs({"positions"});
  c.skeletons["child"] = {dir.path / "child.asf"};
  try {
    ServingModel::load(kModel, c);
    FAIL() << "a missing skeleton file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("skeletons.child: "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("child.asf"), std::string::npos) << e.what();
  }
  // A BVH of joints named as the model's, without the ASF's joint axes (lfemur's is 20 deg
  // about z): the model's angles would bend it the wrong way.
  std::ofstream(dir.path / "other.bvh") << "HIERARCHY\nROOT root\n{\n  OFFSET 0 0 0\n"
                                           "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
                                           "  JOINT lhipjoint\n  {\n    OFFSET 0 0 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
                                           "    JOINT lfemur\n    {\n      OFFSET 0 -10 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
                                           "      End Site\n      {\n        OFFSET 0 -40 0\n      }\n    }\n  }\n}\n"
                                           "MOTION\nFrames: 1\nFrame Time: 0.0166667\n0 90 0 0 0 0 0 0 0 0 0 0\n";
  c.skeletons = {{"other", {dir.path / "other.bvh"}}};
  try {
    ServingModel::load(kModel, c);
    FAIL() << "a skeleton of another convention";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("skeletons.other: BodyForecaster: joint lfemur's axes on skeleton"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("20 deg from the model's"), std::string::npos) << e.what();
  }
}

TEST(DaemonOutputs, AFrameNamingAnotherPersonsSkeletonIsPlacedOnItsBones) {
  PHASECAST_REQUIRE_DATA();
  DaemonConfig c = with_outputs({"root", "positions"});
  c.skeletons["s35"] = {test::cmu_dir() / "35" / "35.asf"};
  const auto model = ServingModel::load(kModel, c);
  ASSERT_EQ(model->skeletons.size(), 2u);
  StreamTable table(model, c);
  Published own, theirs;
  for (std::uint64_t i = 0; i < 120; ++i) {
    proto::PoseFrame f = walk_frame(*model->model, i);
    own = feed(table, f);
    f.stream = "w35";
    f.skeleton = "s35";
    theirs = feed(table, f);
  }
  ASSERT_TRUE(own.outcome.published && theirs.outcome.published) << theirs.outcome.detail;
  EXPECT_EQ(theirs.message.skeleton, "s35");
  EXPECT_TRUE(own.message.skeleton.empty());
  // Every bone of every step is as long as on the skeleton the stream named.
  double differs_m = 0.0;
  for (const auto& [message, named] : {std::pair{&own.message, 0}, std::pair{&theirs.message, 1}}) {
    const auto& entry = model->skeletons[static_cast<std::size_t>(named)];
    const Skeleton& s = *entry.skeleton;
    const int first = s.find_joint(entry.joints.front());
    const auto P = static_cast<int>(entry.joints.size());
    ASSERT_EQ(message->p, P);
    for (int p = 1; p < P; ++p) {
      const SkeletonJoint& joint = s.joints[static_cast<std::size_t>(first + p)];
      const int q = joint.parent - first;
      const double bone_m = joint.offset_m.norm();
      if (named == 1)
        differs_m = std::max(differs_m, std::abs(bone_m - model->skeletons[0].skeleton->joints[static_cast<std::size_t>(first + p)].offset_m.norm()));
      for (int k = 0; k < message->n; ++k) {
        const float* x = &message->position[static_cast<std::size_t>(3 * (k * P + p))];
        const float* y = &message->position[static_cast<std::size_t>(3 * (k * P + q))];
        const double length_m = std::sqrt(std::pow(x[0] - y[0], 2) + std::pow(x[1] - y[1], 2) + std::pow(x[2] - y[2], 2));
        ASSERT_NEAR(length_m, bone_m, 1e-4) << entry.joints[static_cast<std::size_t>(p)] << " step " << k;
      }
    }
  }
  EXPECT_GT(differs_m, 0.01) << "subject 35's bones are not the model's";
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
