#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "phasecast/estimator/online_em.h"

namespace phasecast::online_em_test {  // its own, so that a unity build of the tests sees no clash
namespace {

constexpr int kD = 12, kJ = 3;

/// A fixed basis of J smooth periodic columns at phase phi (D x J, degrees).
Eigen::MatrixXd basis_at(double phi) {
  Eigen::MatrixXd M(kD, kJ);
  for (int d = 0; d < kD; ++d) {
    M(d, 0) = 20.0 + 10.0 * std::sin(phi + 0.4 * d);
    M(d, 1) = 8.0 * std::cos(2.0 * phi + 0.3 * d);
    M(d, 2) = 5.0 * std::sin(3.0 * phi - 0.2 * d);
  }
  return M;
}

/// Runs frames y = M(phi) w + b (+ noise) through the M-step at unit weights.
struct Feeder {
  OnlineEm em;
  std::mt19937 rng{7};
  double phi = 0.0;
  Feeder(const EmConfig& c, double forgetting = 0.95) : em(kD, c, forgetting, 8.0, Eigen::Vector3d(1.0, 0.0, 0.0)) {}

  void frame(const Eigen::VectorXd& w, const Eigen::VectorXd& b, double noise_deg = 0.0,
             const Eigen::VectorXd* override_y = nullptr) {
    phi += 0.1;
    const Eigen::MatrixXd M = basis_at(phi);
    std::normal_distribution<double> n(0.0, 1.0);
    Eigen::VectorXd y = M * w + b;
    for (int d = 0; d < kD; ++d) y(d) += noise_deg * n(rng);
    if (override_y) y = *override_y;
    // The measurement's inputs at R = 1 deg^2: z the residual, L the Cauchy weight of
    // scale 3 (as the estimator's robust weights), 0 where unobserved.
    Eigen::VectorXd L(kD), seen(kD), y0(kD), z(kD);
    const Eigen::VectorXd mu = M * em.style() + em.offset();
    for (int d = 0; d < kD; ++d) {
      const bool on = std::isfinite(y(d));
      seen(d) = on ? 1.0 : 0.0;
      y0(d) = on ? y(d) : 0.0;
      z(d) = on ? y(d) - mu(d) : 0.0;
      L(d) = seen(d) / (1.0 + z(d) * z(d) / 9.0);
    }
    em.step(y, 1.0, M, L.data(), seen.data(), y0.data(), z.data());
  }
};

TEST(OnlineEm, RecoversTheStyleAndTheOffsetsTogether) {
  Feeder f{EmConfig{}};
  const Eigen::Vector3d w(1.2, 0.5, -0.4);
  Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(kD, -6.0, 6.0);
  for (int k = 0; k < 400; ++k) f.frame(w, b, 0.5);
  EXPECT_LT((f.em.style() - w).norm(), 0.05) << f.em.style().transpose();
  EXPECT_LT((f.em.offset() - b).cwiseAbs().maxCoeff(), 1.0) << f.em.offset().transpose();
}

TEST(OnlineEm, ForgetsAnOldStyleAtItsForgettingFactor) {
  EmConfig c;
  c.offsets = false;
  Feeder fast(c, 0.9), slow(c, 0.99);
  const Eigen::Vector3d before(1.0, 0.8, 0.0), after(1.0, -0.8, 0.5);
  const Eigen::VectorXd no_offset = Eigen::VectorXd::Zero(kD);
  for (int k = 0; k < 200; ++k) {
    fast.frame(before, no_offset);
    slow.frame(before, no_offset);
  }
  for (int k = 0; k < 40; ++k) {
    fast.frame(after, no_offset);
    slow.frame(after, no_offset);
  }
  // About 10 frames of memory against 100: 40 frames after the switch the fast one has
  // the new style, the slow one is still between the two.
  EXPECT_LT((fast.em.style() - after).norm(), 0.1) << fast.em.style().transpose();
  EXPECT_GT((slow.em.style() - after).norm(), 0.3) << slow.em.style().transpose();
}

TEST(OnlineEm, AChannelFarOffSnapsItsOffsetAndALoneSpikeWaitsAFrame) {
  EmConfig c;
  Feeder f{c};
  const Eigen::Vector3d w(1.0, 0.3, 0.1);
  const Eigen::VectorXd b = Eigen::VectorXd::Zero(kD);
  for (int k = 0; k < 100; ++k) f.frame(w, b);
  // A lone wild value (1e6 deg) beyond the gate does not go into its offset (which moves
  // only as the style's robust weight of it lets the style move: by hundredths).
  const double offset_before = f.em.offset()(3);
  Eigen::VectorXd spike = basis_at(f.phi + 0.1) * w;
  spike(3) = 1e6;
  f.frame(w, b, 0.0, &spike);
  EXPECT_LT(std::abs(f.em.offset()(3) - offset_before), 0.05);
  EXPECT_FALSE(f.em.snapped(3));
  // Channel 5 jumps by 180 deg (an equivalent Euler solution) and stays: after
  // snap_frames frames its offset takes the whole difference at once.
  Eigen::VectorXd flipped_b = b;
  flipped_b(5) = 180.0;
  bool snapped = false;
  for (int k = 0; k < c.snap_frames; ++k) {
    f.frame(w, flipped_b);
    snapped = snapped || f.em.snapped(5);
  }
  EXPECT_TRUE(snapped);
  EXPECT_NEAR(f.em.offset()(5), 180.0, 1.0);
  EXPECT_LT(f.em.offset().cwiseAbs().maxCoeff() - std::abs(f.em.offset()(5)), 1e-6);  // only channel 5 moved
}

TEST(OnlineEm, AnUnobservedChannelKeepsItsOffsetAndRestartKeepsTheOffsets) {
  Feeder f{EmConfig{}};
  const Eigen::Vector3d w(1.0, 0.2, 0.0);
  Eigen::VectorXd b = Eigen::VectorXd::Constant(kD, 4.0);
  for (int k = 0; k < 300; ++k) f.frame(w, b);
  const double before = f.em.offset()(2);
  for (int k = 0; k < 50; ++k) {
    Eigen::VectorXd y = basis_at(f.phi + 0.1) * w + b;
    y(2) = std::numeric_limits<double>::quiet_NaN();
    f.frame(w, b, 0.0, &y);
  }
  EXPECT_NEAR(f.em.offset()(2), before, 0.05);
  const Eigen::VectorXd offsets = f.em.offset();
  f.em.restart();  // a gap: the statistics start afresh, the offsets carry over
  EXPECT_EQ(f.em.offset(), offsets);
  EXPECT_EQ(f.em.style(), Eigen::Vector3d(1.0, 0.0, 0.0));
  f.em.forget_person();
  EXPECT_EQ(f.em.offset().cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
}  // namespace phasecast::online_em_test
