#include <gtest/gtest.h>

#include <random>

#include "model_fixture.h"
#include "phasecast/error.h"
#include "phasecast/evaluation.h"
#include "phasecast/offline.h"

namespace phasecast::offline_test {  // its own, so that a unity build of the tests sees no clash
namespace {

using test::kTwoPi;

Eigen::MatrixXd generated(const Model& m, const Eigen::VectorXd& w, double omega, double phi0, int frames,
                          double noise_deg, unsigned seed = 5) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise_deg);
  Eigen::MatrixXd y(frames, m.channel_count());
  for (int t = 0; t < frames; ++t) {
    y.row(t) = m.mean(phi0 + omega * t / 60.0, w).transpose();
    for (Eigen::Index d = 0; d < y.cols(); ++d) y(t, d) += n(rng);
  }
  return y;
}

TEST(OfflineEm, RecoversStateAndStyleAndTheLikelihoodImproves) {
  const auto model = test::synthetic_model();
  const BasisTable table(*model);
  const Eigen::VectorXd w = model->training[3].style;
  const double omega = kTwoPi / 0.8, phi0 = 1.3;
  const Eigen::MatrixXd y = generated(*model, w, omega, phi0, 100, 0.5);
  const OfflineFit fit = fit_offline(model, table, y, 60.0, EstimatorConfig{});
  ASSERT_GE(fit.iterations, 2);
  EXPECT_GT(fit.log_likelihood.back(), fit.log_likelihood.front());
  EXPECT_NEAR(std::remainder(fit.phase - (phi0 + omega * 99 / 60.0), kTwoPi), 0.0, 0.03);
  EXPECT_NEAR(fit.omega, omega, 0.03 * omega);
  ASSERT_EQ(fit.smoothed_phase.size(), 100u);
  // The smoothed phase follows the true one along the whole clip.
  for (int t = 0; t < 100; t += 10)
    EXPECT_NEAR(std::remainder(fit.smoothed_phase[static_cast<size_t>(t)] - (phi0 + omega * t / 60.0), kTwoPi), 0.0, 0.05) << t;
  // Open-loop forecast matches the clean continuation.
  Forecast f;
  forecast_offline(fit, *model, table, EstimatorConfig{}, 30, 1 / 60.0, f);
  double se = 0;
  for (int k = 1; k <= 30; ++k)
    se += (f.mean.col(k - 1).cast<double>() - model->mean(phi0 + omega * (99 + k) / 60.0, w)).squaredNorm();
  EXPECT_LT(std::sqrt(se / (30.0 * model->channel_count())), 1.0);
}

TEST(OfflineEm, RecoversOffsetsWithTheStyle) {
  // Every training style, with 10 deg offsets on a third of the channels, over 1.67 s
  // (what the paper's offline protocol adapts on). The offsets are the ridge's: 100
  // frames of 10 deg against offset_prior_frames of 0 (a batch fit does not forget the
  // prior as the on-line sums do), up to what the style takes of the ridge's pull.
  const auto model = test::synthetic_model();
  const BasisTable table(*model);
  const EstimatorConfig cfg;
  const int frames = 100;
  for (std::size_t s = 0; s < model->training.size(); ++s) {
    const Eigen::VectorXd w = model->training[s].style;
    Eigen::MatrixXd y = generated(*model, w, kTwoPi / 1.0, 0.3, frames, 0.3, 11 + static_cast<unsigned>(s));
    Eigen::VectorXd truth = Eigen::VectorXd::Zero(model->channel_count());
    for (Eigen::Index d = 0; d < truth.size(); d += 3) truth(d) = 10.0;
    y.rowwise() += truth.transpose();
    const OfflineFit fit = fit_offline(model, table, y, 60.0, cfg);
    const Eigen::VectorXd ridged = truth * frames / (frames + cfg.em.offset_prior_frames);
    EXPECT_LT((fit.offset - ridged).norm() / std::sqrt(static_cast<double>(truth.size())), 0.25)
        << "deg RMS, style " << s;
    EXPECT_LT((fit.style - w).norm() / w.norm(), 0.02) << "style " << s;
  }
}

TEST(OfflineEm, RefusesASettingOutOfRangeByName) {
  const auto model = test::synthetic_model();
  const BasisTable table(*model);
  const Eigen::MatrixXd y = generated(*model, model->training[0].style, kTwoPi, 0.3, 30, 0.3);
  EstimatorConfig cfg;
  cfg.em.offset_prior_frames = 0.0;  // a channel never observed would divide by zero
  try {
    fit_offline(model, table, y, 60.0, cfg);
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("offset_prior_frames"), std::string::npos) << e.what();
  }
}

TEST(OfflineEm, ProtocolScoresEachSegmentsOpenLoopPrediction) {
  const auto model = test::synthetic_model();
  const Segment s{"clip", generated(*model, model->training[1].style, kTwoPi / 0.95, 0.4, 140, 0.3), {}};
  const EvalResult r = evaluate_offline(model, {s}, EstimatorConfig{}, 1.67);
  ASSERT_EQ(r.segments.size(), 1u);
  EXPECT_EQ(r.protocol, "offline");
  EXPECT_EQ(r.segments[0].model.steps(), 140 - 100);
  EXPECT_LT(r.segments[0].model.mean_rmse_all(), 0.3 * r.segments[0].baselines.at("zero_velocity").mean_rmse_all());
  EXPECT_THROW(evaluate_offline(model, {s}, EstimatorConfig{}, 3.0), Error) << "nothing left to predict";
}

}  // namespace
}  // namespace phasecast::offline_test
