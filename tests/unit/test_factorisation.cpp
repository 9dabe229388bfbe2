#include <gtest/gtest.h>

#include "phasecast/factorisation.h"
#include "phasecast/error.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::kTwoPi;

/// S cycles that are exact mixtures of J known bases.
std::vector<Eigen::MatrixXd> mixtures(const Eigen::MatrixXd& W, int C, int D) {
  std::vector<Eigen::MatrixXd> cycles;
  for (int s = 0; s < W.rows(); ++s) {
    Eigen::MatrixXd y = Eigen::MatrixXd::Zero(C, D);
    for (int c = 0; c < C; ++c)
      for (int d = 0; d < D; ++d)
        for (int j = 0; j < W.cols(); ++j) y(c, d) += W(s, j) * test::basis_value(j, d, kTwoPi * c / C);
    cycles.push_back(y);
  }
  return cycles;
}

Eigen::MatrixXd styles(int S, int J) {
  Eigen::MatrixXd W(S, J);
  for (int s = 0; s < S; ++s)
    for (int j = 0; j < J; ++j) W(s, j) = (j == 0 ? 1.0 : 0.0) + 0.3 * std::sin(1.3 * s + 2.1 * j);
  return W;
}

/// Central differences of `obj` at x against its analytic gradient, every variable.
void expect_gradient_matches(const MapObjective& obj, const Eigen::VectorXd& x, double relative_step, double tolerance) {
  Eigen::VectorXd g, scratch;
  ASSERT_TRUE(std::isfinite(obj(x, g)));
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double eps = relative_step * std::max(1.0, std::abs(x(i)));
    Eigen::VectorXd xp = x, xm = x;
    xp(i) += eps;
    xm(i) -= eps;
    const double fd = (obj(xp, scratch) - obj(xm, scratch)) / (2 * eps);
    EXPECT_NEAR(g(i), fd, tolerance * std::max(1.0, std::abs(fd))) << "variable " << i;
  }
}

TEST(Svd, ExactMixturesAreReconstructedAndTheSpectrumShowsTheRank) {
  const auto cycles = mixtures(styles(6, 3), 32, 9);
  const BilinearFactors f = factorise_svd(cycles, 3);
  ASSERT_EQ(f.singular_values.size(), 6);
  EXPECT_LT(f.singular_values(3), 1e-9 * f.singular_values(0)) << "rank 3 data";
  for (int s = 0; s < 6; ++s) EXPECT_LT(test::relative_error(f.reconstruct(s), cycles[static_cast<size_t>(s)]), 1e-10);
  for (const auto& b : f.bases) EXPECT_NEAR(b.norm(), 1.0, 1e-12);
  EXPECT_GT(f.styles.col(0).sum(), 0.0) << "sign convention";
}

TEST(Svd, RejectsMoreComponentsThanTrials) {
  const auto cycles = mixtures(styles(2, 2), 16, 4);
  EXPECT_THROW(factorise_svd(cycles, 3), Error);
  EXPECT_THROW(factorise_svd(cycles, 0), Error);
}

TEST(Map, AnalyticGradientMatchesFiniteDifferences) {
  // Small problem with noise so every term is active.
  auto cycles = mixtures(styles(4, 2), 8, 3);
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, 0.5);
  for (auto& c : cycles) c += Eigen::MatrixXd::NullaryExpr(c.rows(), c.cols(), [&] { return n(rng); });
  const BilinearFactors init = factorise_svd(cycles, 2);
  const MapObjective obj(cycles, init);
  Eigen::VectorXd x = obj.pack(init);
  x += 0.01 * Eigen::VectorXd::NullaryExpr(x.size(), [&] { return n(rng); }).cwiseProduct(x.cwiseAbs());
  expect_gradient_matches(obj, x, 1e-6, 1e-4);
}

TEST(Map, GpdmGradientIsCorrectWithExplicitKernelParameters) {
  // Prior-dominated setting (large sigma^2): exercises the GPDM term's gradient alone.
  const auto cycles = mixtures(styles(3, 2), 6, 2);
  const BilinearFactors init = factorise_svd(cycles, 2);
  const MapObjective obj(cycles, 2, 1e6, 1e-3, {GpHyper{0.5, 3.0, 0.2, 50.0}, GpHyper{0.1, 1.0, 0.05, 80.0}});
  expect_gradient_matches(obj, obj.pack(init), 1e-6, 1e-5);
}

TEST(Map, RefinementLowersTheObjectiveKeepsTheFitAndNormalisesBases) {
  auto cycles = mixtures(styles(6, 2), 32, 6);
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 0.3);
  for (auto& c : cycles) c += Eigen::MatrixXd::NullaryExpr(c.rows(), c.cols(), [&] { return n(rng); });
  BilinearFactors f = factorise_svd(cycles, 2);
  const MapReport r = refine_map(f, cycles, 100);
  EXPECT_LT(r.objective_after, r.objective_before);
  EXPECT_GT(r.iterations, 0);
  for (const auto& b : f.bases) EXPECT_NEAR(b.norm(), 1.0, 1e-12);
  for (int s = 0; s < 6; ++s) EXPECT_LT(test::relative_error(f.reconstruct(s), cycles[static_cast<size_t>(s)]), 0.05);
}

}  // namespace
}  // namespace phasecast
