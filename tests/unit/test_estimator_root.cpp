// The estimator's root forecast: a person whose root moves as a hand-made root model says,
// faster than it, who then speeds up and turns at once. The forecast follows both.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "model_fixture.h"
#include "phasecast/error.h"
#include "phasecast/estimator.h"
#include "synthetic.h"

namespace phasecast::estimator_root_test {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kRateHz = 60.0, kPeriodS = 1.0, kOmega = 2.0 * kPi / kPeriodS;
constexpr int kPhases = 32;

/// The synthetic joints' model with a root model over kPhases phases: forward 0.6 + omega /
/// 10 m/s (1.23 m/s at kOmega), a sway of 0.15 sin(phi) m/s to the left, 0.9 m high
/// bobbing by 2 cm twice a cycle, no turn.
std::shared_ptr<const Model> swaying_walker() {
  auto m = std::make_shared<Model>(*test::synthetic_model());
  RootModel r;
  Eigen::MatrixXd shared = Eigen::MatrixXd::Zero(kPhases, kRootMotionChannels), per_omega = shared;
  for (int c = 0; c < kPhases; ++c) {
    const double phi = 2.0 * kPi * c / kPhases;
    shared(c, 0) = 0.6;
    shared(c, 1) = 0.15 * std::sin(phi);
    shared(c, 3) = 0.9 + 0.02 * std::cos(2.0 * phi);
  }
  per_omega.col(0).setConstant(0.1);
  r.bases = {shared, per_omega, Eigen::MatrixXd::Zero(kPhases, kRootMotionChannels)};
  r.noise_var = (Eigen::VectorXd(kRootMotionChannels) << 0.01, 0.01, 100.0, 1e-4, 1.0, 1.0).finished();
  m->root_motion = r;
  return m;
}

/// A stream of the synthetic joints (style 1, 0.3) and the root poses of a person at the
/// model's phase, 0.2 m/s faster and 3 cm taller than it; from `change_s` on 0.4 m/s
/// faster still, after turning left by 45 deg in the half second from change_s.
struct Walk {
  Eigen::MatrixXd joints;
  std::vector<RootPose> root;
};

Walk walk(const Model& model, double model_phase_shift, double seconds, double change_s) {
  const MotionClip clip = test::make_clip("walk", Eigen::Vector2d(1.0, 0.3), kPeriodS, 0.0, seconds, 12, kRateHz);
  Walk w{clip.joints, {}};
  Eigen::Vector3d x(0.0, 0.0, 0.0);
  double psi = 0.0;
  Eigen::VectorXd r(kRootMotionChannels);
  for (Eigen::Index t = 0; t < clip.frames(); ++t) {
    const double time = static_cast<double>(t) / kRateHz;
    model.root_motion->mean(kOmega * time + model_phase_shift, kOmega, r);
    const double speed = r(0) + 0.2 + (time >= change_s ? 0.4 : 0.0);
    if (time >= change_s && time < change_s + 0.5) psi += 90.0 * kPi / 180.0 / kRateHz;
    x.z() += (std::cos(psi) * speed - std::sin(psi) * r(1)) / kRateHz;
    x.x() += (std::sin(psi) * speed + std::cos(psi) * r(1)) / kRateHz;
    x.y() = r(3) + 0.03;
    w.root.push_back({x, root_orientation(model.root_motion->frame, psi, 0.0, 0.0)});
  }
  return w;
}

/// The model's phase of the clip's phase 0: what the filter locks to, read after 2-4 s.
double model_phase_shift(const std::shared_ptr<const Model>& model, const Eigen::MatrixXd& joints) {
  Estimator est(model, std::make_shared<const BasisTable>(*model));
  double s = 0.0, c = 0.0;
  for (Eigen::Index t = 0; t < 4 * kRateHz; ++t) {
    const double time = static_cast<double>(t) / kRateHz;
    est.update(time, joints.row(t).transpose());
    if (time < 2.0) continue;
    s += std::sin(est.phase() - kOmega * time);
    c += std::cos(est.phase() - kOmega * time);
  }
  return std::atan2(s, c);
}

TEST(EstimatorRoot, ASpeedUpAndATurnAreFollowedInTheRootForecast) {
  const auto model = swaying_walker();
  const double shift = model_phase_shift(model, test::make_clip("w", Eigen::Vector2d(1.0, 0.3), kPeriodS, 0.0, 4.0, 12, kRateHz).joints);
  const double change_s = 5.0;
  const Walk w = walk(*model, shift, 10.0, change_s);
  Estimator est(model, std::make_shared<const BasisTable>(*model));
  ASSERT_TRUE(est.has_root_motion());
  RootForecast f;
  const int N = 30;
  // Where the 0.5 s forecast misses, at a frame before the change and 4 s after it.
  auto miss_at = [&](double at_s) {
    const auto t = static_cast<Eigen::Index>(std::lround(at_s * kRateHz));
    est.forecast_root(N, 1.0 / kRateHz, f);
    EXPECT_LT((f.now_position_m - w.root[static_cast<size_t>(t)].position_m).norm(), 1e-12) << "step 0: the latest pose";
    const RootPose& truth = w.root[static_cast<size_t>(t + N)];
    const double heading = root_heading_rad(model->root_motion->frame, truth.orientation);
    return std::pair{(f.position_m.col(N - 1) - truth.position_m).norm(),
                     std::abs(std::remainder(f.heading_rad(N - 1) - heading, 2.0 * kPi)) * 180.0 / kPi};
  };
  std::vector<std::pair<double, double>> misses;
  for (Eigen::Index t = 0; t + N < w.joints.rows(); ++t) {
    const double time = static_cast<double>(t) / kRateHz;
    est.update(time, w.joints.row(t).transpose(), &w.root[static_cast<size_t>(t)]);
    if (t == std::lround(4.4 * kRateHz) || t == std::lround((change_s + 0.25) * kRateHz) ||
        t == std::lround((change_s + 2.0) * kRateHz) || t == std::lround(9.0 * kRateHz))
      misses.push_back(miss_at(time));
  }
  ASSERT_EQ(misses.size(), 4u);
  for (const auto& [m, h] : misses) std::printf("root forecast at 0.5 s misses by %.1f mm and %.2f deg\n", 1e3 * m, h);
  // Before the change: the person's own speed and height (2 s time constant, 4.4 s in),
  // and the sway at the model's phase. 0.2 m/s unlearned would miss by 10 cm.
  EXPECT_LT(misses[0].first, 0.03) << "before the change";
  EXPECT_LT(misses[0].second, 1.0);
  // Mid-turn the forecast lags (the turn is the chords', each of a whole cycle): it must
  // have begun to turn. Then it turns on after the person has stopped turning, until the
  // chords of the last 1.5 cycles are both straight again: 2 s after the turn began.
  EXPECT_LT(misses[1].second, 20.0) << "mid-turn, heading (the turn still to come is 22.5 deg)";
  EXPECT_LT(misses[2].first, 0.03) << "1.5 cycles after the turn";
  EXPECT_LT(misses[2].second, 1.0);
  // 4 s after: the new speed learned to within e^-2 (0.4 m/s -> 0.054 m/s: 2.7 cm over
  // 0.5 s), the turn over.
  EXPECT_LT(misses[3].first, 0.04) << "after the change";
  EXPECT_LT(misses[3].second, 1.0);
  EXPECT_NEAR(est.root_tracker()->offsets()(0), 0.6, 0.08) << "the person's speed over the model's";
}

TEST(EstimatorRoot, WithoutPosesTheRootStartsAtTheOriginAndBadPosesAreRefused) {
  const auto model = swaying_walker();
  Estimator est(model, std::make_shared<const BasisTable>(*model));
  RootForecast f;
  EXPECT_THROW(est.forecast_root(5, 0.1, f), Error) << "no frame yet";
  const MotionClip clip = test::make_clip("w", Eigen::Vector2d(1.0, 0.3), kPeriodS, 0.0, 1.0, 12, kRateHz);
  for (Eigen::Index t = 0; t < clip.frames(); ++t) est.update(static_cast<double>(t) / kRateHz, clip.joints.row(t).transpose());
  est.forecast_root(5, 0.1, f);
  EXPECT_NEAR(f.position_m(2, 4), 0.5 * 1.23, 0.05) << "ahead along +Z at the model's speed: " << f.position_m;
  EXPECT_NEAR(f.position_m(0, 4), 0.0, 0.05);
  EXPECT_EQ(f.now_position_m(0), 0.0) << "step 0 at the origin on the floor";
  EXPECT_EQ(f.now_position_m(2), 0.0);
  EXPECT_NEAR(f.now_position_m(1), f.position_m(1, 0), 0.05) << "at the model's height at the frame's phase";
  EXPECT_EQ(f.now_heading_rad, 0.0);
  RootPose skewed;
  skewed.orientation(0, 1) = 0.3;
  const double t_next = static_cast<double>(clip.frames()) / kRateHz;
  try {
    est.update(t_next, clip.joints.row(0).transpose(), &skewed);
    FAIL() << "a skewed orientation was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("0.3 from orthonormal"), std::string::npos) << e.what();
  }
  EXPECT_DOUBLE_EQ(est.time(), t_next - 1.0 / kRateHz) << "the refused frame left the state alone";
  Estimator bare(test::synthetic_model(), std::make_shared<const BasisTable>(*test::synthetic_model()));
  EXPECT_FALSE(bare.has_root_motion());
  EXPECT_THROW(bare.update(0.0, clip.joints.row(0).transpose(), &skewed), Error) << "a bad pose is bad for any model";
  EXPECT_THROW(bare.forecast_root(5, 0.1, f), Error);
}

}  // namespace
}  // namespace phasecast::estimator_root_test
