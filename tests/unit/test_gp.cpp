#include <gtest/gtest.h>

#include "phasecast/gp.h"
#include "phasecast/error.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::kTwoPi;

Eigen::MatrixXd targets(int C, int D) {
  Eigen::MatrixXd y(C, D);
  for (int c = 0; c < C; ++c)
    for (int d = 0; d < D; ++d) y(c, d) = test::basis_value(1, d, kTwoPi * c / C) / 100.0;
  return y;
}

TEST(Gp, LogMarginalLikelihoodGradientMatchesFiniteDifferences) {
  const Eigen::MatrixXd y = targets(16, 3);
  const GpHyper h{0.02, 1.7, 0.003, 5e3};
  Eigen::Vector4d g;
  gp_log_marginal_likelihood(y, h, &g);
  auto at = [&](int i, double dlog) {
    GpHyper p = h;
    double* fields[] = {&p.signal_variance, &p.inv_length_sq, &p.linear_variance, &p.noise_precision};
    *fields[i] *= std::exp(dlog);
    return gp_log_marginal_likelihood(y, p);
  };
  for (int i = 0; i < 4; ++i) {
    const double eps = 1e-5;
    const double fd = (at(i, eps) - at(i, -eps)) / (2 * eps);
    EXPECT_NEAR(g(i), fd, 1e-5 * std::max(1.0, std::abs(fd))) << "parameter " << i;
  }
}

TEST(Gp, FittedHyperparametersImproveTheLikelihoodAndInterpolate) {
  const int C = 32;
  const Eigen::MatrixXd y = targets(C, 4);
  const GpHyper start{y.array().square().mean(), 1.0, 1e-2 * y.array().square().mean(), 1e4 / y.array().square().mean()};
  const GpHyper fitted = fit_gp_hyper(y);
  EXPECT_GT(gp_log_marginal_likelihood(y, fitted), gp_log_marginal_likelihood(y, start));
  const PhaseGp gp(fitted, y);
  // Between grid points the smooth truth is recovered.
  for (double phi : {0.05, 1.0, 2.5, 4.0, 6.2}) {
    for (int d = 0; d < 4; ++d)
      EXPECT_NEAR(gp.mean(phi)(d), test::basis_value(1, d, phi) / 100.0, 2e-3) << "phi " << phi << " d " << d;
  }
  // Periodic by construction.
  EXPECT_LT((gp.mean(0.3) - gp.mean(0.3 + kTwoPi)).norm(), 1e-12);
  EXPECT_LT(gp.variance(kTwoPi * 5 / C), 1e-3 * fitted.signal_variance);
}

TEST(Gp, PhaseDerivativeMatchesFiniteDifferences) {
  const Eigen::MatrixXd y = targets(24, 3);
  const PhaseGp gp(GpHyper{0.05, 2.0, 0.01, 1e5}, y);
  for (double phi : {0.0, 1e-8, 3.1, kTwoPi - 1e-9, 5.0}) {
    const double eps = 1e-6;
    const Eigen::VectorXd fd = (gp.mean(phi + eps) - gp.mean(phi - eps)) / (2 * eps);
    EXPECT_LT((gp.dmean_dphi(phi) - fd).norm(), 1e-6 * std::max(1.0, fd.norm())) << phi;
  }
}

TEST(Gp, RebuiltFromStoredWeightsPredictsTheSame) {
  const Eigen::MatrixXd y = targets(16, 2);
  const PhaseGp a(GpHyper{0.05, 2.0, 0.01, 1e5}, y);
  const PhaseGp b = PhaseGp::from_weights(a.hyper(), a.weights());
  EXPECT_EQ(a.mean(1.234), b.mean(1.234));
  EXPECT_EQ(a.variance(1.234), b.variance(1.234));
  EXPECT_THROW(PhaseGp::from_weights(a.hyper(), Eigen::MatrixXd::Ones(1, 3)), Error);
}

}  // namespace
}  // namespace phasecast
