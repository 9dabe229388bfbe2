#include <gtest/gtest.h>

#include "model_fixture.h"
#include "phasecast/basis.h"
#include "phasecast/error.h"

namespace phasecast {
namespace {

using test::kTwoPi;

TEST(BasisTable, MatchesTheExactGpMeanWithinAHundredthOfADegree) {
  const auto model = test::synthetic_model();
  const BasisTable table(*model);
  const Eigen::VectorXd w = model->mean_style;
  Eigen::VectorXd mean(model->channel_count()), dmean(model->channel_count());
  Eigen::MatrixXd M(model->channel_count(), model->style_count());
  double worst = 0.0, worst_slope = 0.0;
  for (int i = 0; i <= 2000; ++i) {
    const double phi = -0.3 + i * (kTwoPi + 0.6) / 2000;  // beyond [0, 2 pi) on both sides
    table.mean(phi, w, mean, dmean);
    worst = std::max(worst, (mean - model->mean(phi, w)).cwiseAbs().maxCoeff());
    Eigen::VectorXd slope = Eigen::VectorXd::Zero(model->channel_count());
    for (int j = 0; j < model->style_count(); ++j) slope += w(j) * model->bases[static_cast<size_t>(j)].dmean_dphi(phi);
    worst_slope = std::max(worst_slope, (dmean - slope).cwiseAbs().maxCoeff() / std::max(1.0, slope.cwiseAbs().maxCoeff()));
    table.basis(phi, M);
    EXPECT_LT((M * w - mean).cwiseAbs().maxCoeff(), 1e-6);
  }
  EXPECT_LT(worst, 0.01) << "degrees";
  EXPECT_LT(worst_slope, 1e-2) << "the slope of the interpolant is a secant";
}

TEST(BasisTable, LatentVarianceFollowsTheGps) {
  const auto model = test::synthetic_model();
  const BasisTable table(*model);
  const Eigen::Vector2d w(1.0, 0.5);
  for (double phi : {0.0, 0.77, 3.0, 6.2}) {
    const double exact = model->variance(phi, w)(0) - model->r_deg2(0);
    EXPECT_NEAR(table.latent_variance(phi, w), exact, 1e-3 * std::max(exact, 1e-6) + 1e-12);
  }
}

/// The model with J style bases (the synthetic model's, repeated), for every unrolled size.
Model with_styles(const Model& base, int J) {
  Model m = base;
  m.bases.clear();
  for (int j = 0; j < J; ++j) m.bases.push_back(base.bases[static_cast<size_t>(j % base.style_count())]);
  return m;
}

/// A style with weights of both signs and sizes.
Eigen::VectorXd mixed_style(int J) {
  Eigen::VectorXd w(J);
  for (int j = 0; j < J; ++j) w(j) = 1.0 / (j + 1) - 0.2 * (j % 3);
  return w;
}

TEST(BasisTable, TheUnrolledCombinationHoldsForEveryStyleCount) {
  // mean() combines up to 8 styles per pass with the style count fixed at compile time;
  // J = 1..11 covers every unrolled size and a second, accumulating pass.
  const auto base = test::synthetic_model();
  for (int J = 1; J <= 11; ++J) {
    const Model m = with_styles(*base, J);
    const BasisTable table(m);
    const Eigen::VectorXd w = mixed_style(J);
    Eigen::VectorXf mean(m.channel_count()), dmean(m.channel_count());
    Eigen::MatrixXd M(m.channel_count(), J);
    for (double phi : {0.0, 0.4, 2.5, 6.1}) {
      table.mean(phi, w, mean.data(), dmean.data());
      table.basis(phi, M);
      EXPECT_LT((M * w - mean.cast<double>()).cwiseAbs().maxCoeff(), 1e-3) << "J = " << J << ", phi = " << phi;
    }
  }
}

TEST(BasisTable, TheForecastsStepsAreExactlyTheSingleEvaluations) {
  // mean_steps (the forecast's 30 steps in one call) must give bit for bit the mean and
  // slope a call of mean<float> per step gives, for every style count (J = 1..11: the
  // one-pass kernels and the multi-pass fallback) and across the wrap at 2 pi.
  const auto base = test::synthetic_model();
  for (int J = 1; J <= 11; ++J) {
    const Model m = with_styles(*base, J);
    const BasisTable table(m);
    const Eigen::VectorXd w = mixed_style(J);
    const int D = m.channel_count(), steps = 30;
    const double phi0 = 5.9, dphi = 0.11;  // crosses 2 pi at step 4
    Eigen::MatrixXf mean(D, steps), dmean(D, steps), one(D, 1), done(D, 1);
    Eigen::VectorXd latent(steps);
    table.mean_steps(phi0, dphi, steps, w, mean.data(), dmean.data(), latent.data());
    for (int k = 0; k < steps; ++k) {
      double l = 0.0;
      table.mean<float>(phi0 + dphi * (k + 1), w, one.data(), done.data(), &l);
      ASSERT_TRUE((mean.col(k).array() == one.col(0).array()).all()) << "J = " << J << ", step " << k + 1;
      ASSERT_TRUE((dmean.col(k).array() == done.col(0).array()).all()) << "J = " << J << ", step " << k + 1;
      // The latent sum may be contracted to FMA in the kernel's x86-64-v3 build: to rounding.
      ASSERT_NEAR(latent(k), l, 1e-12 * l) << "J = " << J << ", step " << k + 1;
    }
  }
}

TEST(BasisTable, RejectsTooFewNodes) { EXPECT_THROW(BasisTable(*test::synthetic_model(), 4), Error); }

}  // namespace
}  // namespace phasecast
