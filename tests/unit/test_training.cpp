#include <gtest/gtest.h>

#include <algorithm>
#include <numbers>

#include "phasecast/error.h"
#include "phasecast/training.h"
#include "skeletons.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::kTwoPi;

struct Truth {
  Eigen::Vector2d style;
  double period_s;
  double phi0;
};

const std::vector<Truth> kTruth = {
    {{1.0, 0.2}, 1.05, 0.3}, {{0.9, 0.5}, 0.95, 2.0}, {{1.1, -0.2}, 1.2, 4.1},
    {{0.8, 0.1}, 0.75, 5.5}, {{1.0, 0.8}, 0.7, 1.2},  {{1.2, 0.3}, 0.88, 3.3},
};

std::vector<MotionClip> synthetic_trials(double noise_deg) {
  std::vector<MotionClip> clips;
  for (size_t s = 0; s < kTruth.size(); ++s)
    clips.push_back(test::make_clip(std::string(1, 't').append(std::to_string(s)), kTruth[s].style, kTruth[s].period_s, kTruth[s].phi0,
                                    2.6, 12, 120.0, noise_deg, static_cast<unsigned>(s + 1)));
  return clips;
}

TrainOptions options() {
  TrainOptions o;
  o.styles = 2;
  o.phases = 32;
  o.map_iterations = 100;
  return o;
}

TEST(Training, RecoversPeriodsPhasesAndStyleMixtures) {
  const auto clips = synthetic_trials(0.3);
  TrainReport report;
  const Model m = train_model(clips, options(), &report);
  ASSERT_EQ(m.training.size(), kTruth.size());
  ASSERT_EQ(m.style_count(), 2);
  EXPECT_EQ(m.channel_count(), 12);
  EXPECT_EQ(report.reference_trial, "t4") << "shortest period is the phase reference";
  const double ref_phi0 = kTruth[4].phi0;
  for (size_t s = 0; s < kTruth.size(); ++s) {
    const auto& tr = report.trials[s];
    ASSERT_TRUE(tr.used) << tr.name << ": " << tr.excluded_because;
    EXPECT_NEAR(tr.period_s, kTruth[s].period_s, 0.01 * kTruth[s].period_s) << tr.name;
    // Model phase at frame 0 is -shift; the truth is phi0_s - phi0_ref.
    EXPECT_NEAR(std::remainder(-tr.phase_shift_rad - (kTruth[s].phi0 - ref_phi0), kTwoPi), 0.0, 0.05) << tr.name;
    EXPECT_LT(tr.rmse_deg, 0.3) << tr.name;
    // The model with the trial's style, at the trial's phase, reproduces the clean motion.
    const MotionClip clean = test::make_clip("c", kTruth[s].style, kTruth[s].period_s, kTruth[s].phi0, 2.0, 12, 60.0);
    double se = 0;
    for (Eigen::Index t = 0; t < clean.frames(); ++t) {
      const double phi = kTruth[s].phi0 - ref_phi0 + kTwoPi * t / (kTruth[s].period_s * 60.0);
      se += (m.mean(phi, m.training[s].style) - clean.joints.row(t).transpose()).squaredNorm();
    }
    EXPECT_LT(std::sqrt(se / static_cast<double>(clean.joints.size())), 0.5) << tr.name;
  }
  // omega range spans the training cycles.
  EXPECT_NEAR(m.omega_max, kTwoPi / 0.7, 0.01 * kTwoPi / 0.7);
  EXPECT_NEAR(m.omega_min, kTwoPi / 1.2, 0.01 * kTwoPi / 1.2);
  // R is close to the injected noise (0.3 deg), not to the signal.
  EXPECT_GT(std::sqrt(m.r_deg2.mean()), 0.2);
  EXPECT_LT(std::sqrt(m.r_deg2.mean()), 0.6);
  EXPECT_GT(m.q_phase, 0.0);
  EXPECT_TRUE(report.map_ran);
  EXPECT_LT(report.map.objective_after, report.map.objective_before);
}

TEST(Training, NonPeriodicTrialsAreReportedAndExcluded) {
  auto clips = synthetic_trials(0.2);
  MotionClip kick = clips[0];
  kick.name = "kick";
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 2.0);
  for (Eigen::Index d = 0; d < kick.joints.cols(); ++d) {
    double v = 0;
    for (Eigen::Index t = 0; t < kick.joints.rows(); ++t) kick.joints(t, d) = v += n(rng);
  }
  clips.insert(clips.begin() + 2, kick);
  TrainReport report;
  const Model m = train_model(clips, options(), &report);
  EXPECT_EQ(m.training.size(), kTruth.size());
  ASSERT_EQ(report.trials.size(), kTruth.size() + 1);
  EXPECT_FALSE(report.trials[2].used);
  EXPECT_EQ(report.trials[2].name, "kick");
  EXPECT_FALSE(report.trials[2].excluded_because.empty());
}

TEST(Training, IsDeterministic) {
  const auto clips = synthetic_trials(0.3);
  EXPECT_EQ(encode_model(train_model(clips, options())), encode_model(train_model(clips, options())));
}

TEST(Training, MismatchedChannelsAndTooFewTrialsAreErrors) {
  auto clips = synthetic_trials(0.0);
  TrainOptions o = options();
  o.styles = 7;
  EXPECT_THROW(train_model(clips, o), Error);
  clips[3].joint_channels[5] = "other.rx";
  EXPECT_THROW(train_model(clips, options()), Error);
}

TEST(Training, ChannelsAreMatchedByNameAcrossTrials) {
  auto clips = synthetic_trials(0.0);
  // Swap two columns and their names in one trial: same data, different order.
  MotionClip& c = clips[2];
  c.joints.col(0).swap(c.joints.col(7));
  std::swap(c.joint_channels[0], c.joint_channels[7]);
  const Model a = train_model(synthetic_trials(0.0), options());
  const Model b = train_model(clips, options());
  EXPECT_LT((a.mean(1.0, a.mean_style) - b.mean(1.0, b.mean_style)).norm(), 1e-9);
}

/// The synthetic trials on a skeleton: a root walking along heading_rad about +Y (its own
/// +Z ahead), at a speed that surges twice a cycle and a height that bobs twice a cycle,
/// phase-locked to the joints; 1.3 m a cycle, so the speed is linear in the cadence.
struct RootTruth {
  double speed(size_t s) const { return 1.3 / kTruth[s].period_s; }
};

std::vector<MotionClip> walking_trials(double heading_rad) {
  const auto skeleton = test::synthetic_skeleton();
  std::vector<MotionClip> clips = synthetic_trials(0.3);
  for (size_t s = 0; s < clips.size(); ++s) {
    MotionClip& c = clips[s];
    c.skeleton = skeleton;
    const double dt = 1.0 / c.rate_hz;
    double travelled = 0.0;
    for (Eigen::Index t = 0; t < c.frames(); ++t) {
      const double phi = kTruth[s].phi0 + kTwoPi * static_cast<double>(t) * dt / kTruth[s].period_s;
      travelled += RootTruth{}.speed(s) * (1.0 + 0.1 * std::cos(2.0 * phi)) * dt;
      c.root(t, 0) = travelled * std::sin(heading_rad);
      c.root(t, 1) = 0.9 + 0.02 * std::cos(2.0 * phi);
      c.root(t, 2) = travelled * std::cos(heading_rad);
      c.root(t, 4) = heading_rad * 180.0 / std::numbers::pi;
    }
  }
  return clips;
}

TEST(Training, RootMotionIsLearnedAtTheJointsPhaseAndCadence) {
  const auto clips = walking_trials(0.6);
  TrainReport report;
  const Model m = train_model(clips, options(), &report);
  ASSERT_TRUE(m.root_motion);
  EXPECT_EQ(m.root_motion->frame.joint, 0);
  EXPECT_LT((m.root_motion->frame.forward_local - Eigen::Vector3d::UnitZ()).norm(), 1e-3);
  // Model phase psi is trial phase psi + phi0 of the reference trial (t4, the shortest period).
  Eigen::VectorXd r(kRootMotionChannels);
  for (size_t s = 0; s < kTruth.size(); ++s)
    for (double psi : {0.0, 1.0, 2.5, 4.0}) {
      const double phi = psi + kTruth[4].phi0;
      m.root_motion->mean(psi, kTwoPi / m.training[s].period_s, r);
      EXPECT_NEAR(r(0), RootTruth{}.speed(s) * (1.0 + 0.1 * std::cos(2.0 * phi)), 0.03) << "trial " << s << " at " << psi;
      EXPECT_NEAR(r(1), 0.0, 0.01) << "no sideways speed";
      EXPECT_NEAR(r(2), 0.0, 0.1) << "no turn, deg/s";
      EXPECT_NEAR(r(3), 0.9 + 0.02 * std::cos(2.0 * phi), 0.003) << "height";
    }
  const Model back = decode_model(encode_model(m), "m.pcm");
  ASSERT_TRUE(back.root_motion);
  EXPECT_EQ(back.root_motion->bases, m.root_motion->bases);
  EXPECT_EQ(encode_model(back), encode_model(m));
}

TEST(Training, TrialsWithoutSkeletonOrTravelHaveNoRootMotionAndSaySo) {
  std::vector<std::string> lines;
  EXPECT_FALSE(train_model(synthetic_trials(0.3), options(), nullptr, [&](const std::string& l) { lines.push_back(l); })
                   .root_motion);
  EXPECT_NE(std::find(lines.begin(), lines.end(), "root motion: none, the trials have no skeleton"), lines.end());
  auto standing = walking_trials(0.0);
  for (auto& c : standing) c.root.col(2).setZero();  // bobbing on the spot
  lines.clear();
  EXPECT_FALSE(train_model(standing, options(), nullptr, [&](const std::string& l) { lines.push_back(l); }).root_motion);
  EXPECT_TRUE(std::any_of(lines.begin(), lines.end(), [](const std::string& l) { return l.find("never moves") != std::string::npos; }));
}

}  // namespace
}  // namespace phasecast
