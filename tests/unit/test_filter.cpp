#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "phasecast/error.h"
#include "phasecast/filter.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::kTwoPi;

// Observation model for the tests: h_d(phi) = a_d sin(k_d phi + p_d), degrees.
constexpr int kD = 6;
double h(int d, double phi) { return (10.0 + 4 * d) * std::sin((1 + d % 2) * phi + 0.5 * d); }
double dh(int d, double phi) { return (10.0 + 4 * d) * (1 + d % 2) * std::cos((1 + d % 2) * phi + 0.5 * d); }

struct Frame {
  Eigen::VectorXd innovation{kD}, jacobian{kD};
};
Frame linearise(const Eigen::VectorXd& y, double phi) {
  Frame f;
  for (int d = 0; d < kD; ++d) {
    f.innovation(d) = y(d) - h(d, phi);
    f.jacobian(d) = dh(d, phi);
  }
  return f;
}
Eigen::VectorXd observe(double phi) {
  Eigen::VectorXd y(kD);
  for (int d = 0; d < kD; ++d) y(d) = h(d, phi);
  return y;
}

TEST(WrapPhase, KeepsEveryValueInZeroToTwoPi) {
  EXPECT_EQ(wrap_phase(0.0), 0.0);
  EXPECT_EQ(wrap_phase(kTwoPi), 0.0);
  EXPECT_NEAR(wrap_phase(kTwoPi - 1e-12), kTwoPi - 1e-12, 1e-15);
  EXPECT_NEAR(wrap_phase(-0.5), kTwoPi - 0.5, 1e-12);
  EXPECT_NEAR(wrap_phase(7 * kTwoPi + 1.0), 1.0, 1e-9);
  for (double phi : {-1e-18, -1e-300, -kTwoPi * 1e-17}) {
    const double w = wrap_phase(phi);
    EXPECT_GE(w, 0.0);
    EXPECT_LT(w, kTwoPi);
  }
}

TEST(PhaseEkf, PredictAdvancesAndWrapsThePhaseAndPropagatesCovariance) {
  PhaseEkf f;
  Eigen::Matrix2d P;
  P << 0.3, 0.05, 0.05, 0.2;
  f.reset(1.0, kTwoPi - 0.1, P);
  f.predict(0.25, {0.4, 0.1});
  EXPECT_NEAR(f.phase(), 0.15, 1e-12);
  EXPECT_EQ(f.omega(), 1.0);
  Eigen::Matrix2d A;
  A << 1, 0, 0.25, 1;
  Eigen::Matrix2d expect = A * P * A.transpose();
  expect(0, 0) += 0.4 * 0.25;
  expect(1, 1) += 0.1 * 0.25;
  EXPECT_LT((f.covariance() - expect).norm(), 1e-14);
  // Negative omega runs the phase backwards through 0.
  f.reset(-2.0, 0.1, P);
  f.predict(0.1, {});
  EXPECT_NEAR(f.phase(), kTwoPi - 0.1, 1e-12);
  EXPECT_THROW(f.predict(-0.01, {}), Error);
}

TEST(PhaseEkf, InformationFormEqualsTheStandardKalmanUpdate) {
  std::mt19937 rng(2);
  std::normal_distribution<double> n(0, 1);
  PhaseEkf f;
  Eigen::Matrix2d P;
  P << 0.5, 0.1, 0.1, 0.3;
  f.reset(6.0, 2.0, P);
  Eigen::VectorXd r(kD), hphi(kD), rinv(kD);
  for (int d = 0; d < kD; ++d) {
    r(d) = 3 * n(rng);
    hphi(d) = 20 * n(rng);
    rinv(d) = 1.0 / (4.0 + d);
  }
  ASSERT_EQ(f.correct(r, hphi, rinv), kD);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(kD, 2);
  H.col(1) = hphi;
  const Eigen::MatrixXd S = H * P * H.transpose() + Eigen::MatrixXd(rinv.cwiseInverse().asDiagonal());
  const Eigen::MatrixXd K = P * H.transpose() * S.inverse();  // eq. 20 with its inverse
  const Eigen::Vector2d dx = K * r;
  const Eigen::Matrix2d Pk = (Eigen::Matrix2d::Identity() - K * H) * P;
  EXPECT_NEAR(f.omega(), 6.0 + dx(0), 1e-10);
  EXPECT_NEAR(f.phase(), wrap_phase(2.0 + dx(1)), 1e-10);
  EXPECT_LT((f.covariance() - Pk).norm(), 1e-10);
}

TEST(PhaseEkf, ConvergesToTheTruePhaseAndSpeed) {
  std::mt19937 rng(4);
  std::normal_distribution<double> n(0, 1.0);
  const double omega = 6.5, dt = 1.0 / 60;
  PhaseEkf f;
  f.reset(5.5, 1.3, Eigen::Vector2d(1.0, 0.2).asDiagonal());
  const Eigen::VectorXd rinv = Eigen::VectorXd::Constant(kD, 1.0);  // 1 deg noise
  double phi = 1.0;
  for (int t = 0; t < 120; ++t) {
    phi += omega * dt;
    Eigen::VectorXd y = observe(phi);
    for (int d = 0; d < kD; ++d) y(d) += n(rng);
    f.predict(dt, {0.5, 0.01});
    const Frame fr = linearise(y, f.phase());
    f.correct(fr.innovation, fr.jacobian, rinv);
  }
  EXPECT_NEAR(std::remainder(f.phase() - phi, kTwoPi), 0.0, 0.02);
  EXPECT_NEAR(f.omega(), omega, 0.15);
}

TEST(PhaseEkf, PredictAndUpdateAreTheSharedTransitionAndInformationUpdate) {
  // The offline fit runs its unwrapped pass on the same two steps: they must be the
  // filter's own, bit for bit.
  Eigen::Matrix2d P;
  P << 0.5, 0.1, 0.1, 0.3;
  const ProcessNoise q{0.7, 0.02};
  PhaseEkf f;
  f.reset(6.0, 2.0, P);
  f.predict(0.02, q);
  const Eigen::Matrix2d Pp = propagate_covariance(P, 0.02, q);
  EXPECT_EQ(f.covariance(), Pp);
  Eigen::Matrix2d A;
  A << 1.0, 0.0, 0.02, 1.0;
  EXPECT_LT((Pp - (A * P * A.transpose() + Eigen::Vector2d(0.7 * 0.02, 0.02 * 0.02).asDiagonal().toDenseMatrix())).norm(),
            1e-15);
  const Eigen::VectorXd h = Eigen::VectorXd::LinSpaced(kD, -20.0, 30.0), r = Eigen::VectorXd::LinSpaced(kD, 2.0, -1.0);
  const Eigen::VectorXd rinv = Eigen::VectorXd::Constant(kD, 0.25);
  double a = 0.0, b = 0.0;
  for (int d = 0; d < kD; ++d) {
    a += h(d) * h(d) * rinv(d);
    b += h(d) * r(d) * rinv(d);
  }
  const PhasePosterior post = information_update(Pp, a, b);
  const double omega = f.omega(), phi = f.phase();
  ASSERT_EQ(f.correct(r, h, rinv), kD);
  EXPECT_EQ(f.omega(), omega + post.dx(0));
  EXPECT_EQ(f.phase(), wrap_phase(phi + post.dx(1)));
  EXPECT_EQ(f.covariance(), 0.5 * (post.covariance + post.covariance.transpose()));
}

TEST(PhaseEkf, UnobservedChannelsAreLeftOut) {
  const Eigen::Matrix2d P = Eigen::Vector2d(0.5, 0.1).asDiagonal();
  const Frame fr = linearise(observe(2.2), 2.0);
  Eigen::VectorXd rinv = Eigen::VectorXd::Constant(kD, 0.5);
  rinv(1) = rinv(4) = 0.0;
  PhaseEkf masked, subset;
  masked.reset(6.0, 2.0, P);
  EXPECT_EQ(masked.correct(fr.innovation, fr.jacobian, rinv), kD - 2);
  // Same as the update with those channels removed (garbage in them is ignored).
  Eigen::VectorXd r(kD - 2), j(kD - 2), ri(kD - 2);
  for (int d = 0, k = 0; d < kD; ++d)
    if (rinv(d) > 0) {
      r(k) = fr.innovation(d);
      j(k) = fr.jacobian(d);
      ri(k++) = rinv(d);
    }
  subset.reset(6.0, 2.0, P);
  subset.correct(r, j, ri);
  EXPECT_NEAR(masked.phase(), subset.phase(), 1e-14);
  EXPECT_NEAR(masked.omega(), subset.omega(), 1e-14);
  // Nothing observed: a pure prediction.
  PhaseEkf none;
  none.reset(6.0, 2.0, P);
  EXPECT_EQ(none.correct(fr.innovation, fr.jacobian, Eigen::VectorXd::Zero(kD)), 0);
  EXPECT_EQ(none.phase(), 2.0);
  EXPECT_EQ(none.covariance(), P);
}

TEST(PhaseEkf, OmegaClampKeepsTheTrainingRange) {
  PhaseEkf f;
  f.reset(-1.0, 0.0, Eigen::Matrix2d::Identity());
  f.clamp_omega(2.0, 9.0);
  EXPECT_EQ(f.omega(), 2.0);
  f.reset(20.0, 0.0, Eigen::Matrix2d::Identity());
  f.clamp_omega(2.0, 9.0);
  EXPECT_EQ(f.omega(), 9.0);
}

}  // namespace
}  // namespace phasecast
