#include <gtest/gtest.h>

#include <cmath>

#include "phasecast/constants.h"
#include "phasecast/estimator/hold_fallback.h"

namespace phasecast::hold_fallback_test {  // its own, so that a unity build of the tests sees no clash
namespace {

constexpr int kD = 4;
constexpr double kDt = 1.0 / 60;

/// Feed frames y(t) with the model predicting model(t + h) for each; returns the last weight.
template <typename Frame, typename Model>
float run(HoldFallback& hold, double seconds, Frame frame, Model model, double t0 = 0.0) {
  for (int k = 0; k * kDt < seconds; ++k) {
    const double t = t0 + k * kDt;
    const Eigen::VectorXd y = frame(t);
    hold.score(t, k == 0 ? 0.0 : kDt, y);
    const Eigen::VectorXd p = model(t + HoldFallback::kScoreS);
    for (int d = 0; d < kD; ++d) hold.prediction()[d] = static_cast<float>(p(d));
    hold.remember(t, y);
  }
  return hold.weight();
}

Eigen::VectorXd walking(double t) {
  Eigen::VectorXd y(kD);
  for (int d = 0; d < kD; ++d) y(d) = 20.0 * std::sin(kTwoPi * t + d);
  return y;
}

TEST(HoldFallback, AWalkTheModelPredictsGivesTheHeldPoseNoShare) {
  HoldFallback hold(kD, HoldConfig{});
  EXPECT_EQ(run(hold, 3.0, walking, walking), 0.0f);
  EXPECT_EQ(hold.still_since_s(), -std::numeric_limits<double>::infinity());
}

TEST(HoldFallback, APersonWhoStopsIsForecastToStayStill) {
  HoldFallback hold(kD, HoldConfig{});
  run(hold, 2.0, walking, walking);
  // Stopped at the pose of t = 2 s, while the model walks on.
  const Eigen::VectorXd stopped = walking(2.0);
  // Its share comes once the held pose has been still over h and the scores (0.3 s) have
  // forgotten the walk's frames.
  const float w = run(hold, 2.0, [&](double) { return stopped; }, walking, 2.0);
  EXPECT_GT(w, 0.95f);
  EXPECT_GT(hold.still_since_s(), 3.9);
  for (int d = 0; d < kD; ++d) EXPECT_FLOAT_EQ(hold.latest_frame()[d], static_cast<float>(stopped(d)));
  // Walking again: the held pose loses its share within a few tenths of a second.
  EXPECT_LT(run(hold, 0.6, walking, walking, 4.0), 0.05f);
}

TEST(HoldFallback, AYoungModelIsNotReplacedBeforeThreeScores) {
  HoldFallback hold(kD, HoldConfig{});
  const Eigen::VectorXd still = Eigen::VectorXd::Constant(kD, 5.0);
  // Predictions are scored from h (12 frames) on; the third score comes at frame 14.
  EXPECT_EQ(run(hold, 13.5 * kDt, [&](double) { return still; }, walking), 0.0f);
  EXPECT_GT(run(hold, 1.0, [&](double) { return still; }, walking, 14 * kDt), 0.9f);
}

TEST(HoldFallback, ResetForgetsTheScoresAndTheFrames) {
  HoldFallback hold(kD, HoldConfig{});
  const Eigen::VectorXd still = Eigen::VectorXd::Constant(kD, 5.0);
  run(hold, 1.0, [&](double) { return still; }, walking);
  hold.reset();
  EXPECT_EQ(hold.weight(), 0.0f);
  for (int d = 0; d < kD; ++d) EXPECT_TRUE(std::isnan(hold.latest_frame()[d]));
}

}  // namespace
}  // namespace phasecast::hold_fallback_test
