#include <gtest/gtest.h>

#include "model_fixture.h"
#include "phasecast/evaluation.h"

namespace phasecast {
namespace {

using test::kTwoPi;

Segment generated(const std::shared_ptr<const Model>& m, const std::string& name, const Eigen::VectorXd& w,
                  double period_s, double seconds) {
  Segment s{name, Eigen::MatrixXd(static_cast<Eigen::Index>(seconds * 60), m->channel_count())};
  for (Eigen::Index t = 0; t < s.frames.rows(); ++t) s.frames.row(t) = m->mean(kTwoPi * t / (60 * period_s), w).transpose();
  return s;
}

TEST(Evaluation, ScoresTheRightFramesAndComputesTheBaselinesExactly) {
  const auto model = test::synthetic_model();
  const auto seg = generated(model, "a", model->training[0].style, 1.0, 2.0);  // 120 frames
  const EvalResult r = evaluate_online(model, {seg}, EstimatorConfig{});
  ASSERT_EQ(r.segments.size(), 1u);
  const SegmentResult& s = r.segments[0];
  EXPECT_EQ(r.steps, 30);
  EXPECT_EQ(s.frames, 120);
  EXPECT_EQ(s.scored, 120 - 12 - 30) << "from 0.2 s to the last frame whose horizon fits";
  // Zero velocity at step k, recomputed by hand.
  double sse = 0;
  for (int t = 12; t < 90; ++t) sse += (seg.frames.row(t + 30) - seg.frames.row(t)).squaredNorm();
  EXPECT_NEAR(s.baselines.at("zero_velocity").rmse_all(30), std::sqrt(sse / (78.0 * model->channel_count())), 1e-9);
  // A noise-free stream from the model itself is forecast far better than zero velocity.
  EXPECT_LT(s.model.rmse_all(30), 0.2 * s.baselines.at("zero_velocity").rmse_all(30));
  EXPECT_GE(s.coverage_2std, 0.9);
  EXPECT_EQ(r.overall.scored, s.scored);
  EXPECT_NEAR(r.overall.model.mean_rmse_all(), s.model.mean_rmse_all(), 1e-12);
}

TEST(Evaluation, SegmentsArePlayedBackToBackAndPooled) {
  const auto model = test::synthetic_model();
  const auto a = generated(model, "walk", model->training[0].style, 1.05, 2.0);
  const auto b = generated(model, "run", model->training[4].style, 0.7, 1.5);
  const EvalResult r = evaluate_online(model, {a, b}, EstimatorConfig{});
  ASSERT_EQ(r.segments.size(), 2u);
  EXPECT_EQ(r.overall.scored, r.segments[0].scored + r.segments[1].scored);
  const double pooled = std::sqrt((r.segments[0].model.sse_all(29) + r.segments[1].model.sse_all(29)) /
                                  (r.overall.scored * static_cast<double>(model->channel_count())));
  EXPECT_NEAR(r.overall.model.rmse_all(30), pooled, 1e-12);
  EXPECT_LT(r.segments[1].model.rmse_all(30), 0.4 * r.segments[1].baselines.at("zero_velocity").rmse_all(30));
}

TEST(Evaluation, BodyMaskLeavesOutHandsFingersAndThumbs) {
  const auto mask = body_channel_mask({"rhand.rx", "rfingers.rx", "lthumb.rz", "rwrist.ry", "lfemur.rx"});
  EXPECT_EQ(mask, (std::vector<bool>{false, false, false, true, true}));
}

}  // namespace
}  // namespace phasecast
