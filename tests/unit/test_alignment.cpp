#include <gtest/gtest.h>

#include "phasecast/alignment.h"
#include "phasecast/error.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::kTwoPi;
using test::make_clip;

TEST(Period, RecoversAKnownFullCycleToSubFramePrecision) {
  for (double period_s : {0.7, 0.93, 1.1, 1.37}) {
    const Eigen::Vector2d style(1.0, 0.4);
    const MotionClip c = make_clip("p", style, period_s, 0.3, 3.5, 12, 60.0, 0.5);
    const PeriodEstimate e = estimate_period(c.joints, 60.0);
    ASSERT_TRUE(e.periodic) << e.reason;
    EXPECT_NEAR(e.period_frames / 60.0, period_s, 0.004 * period_s) << "period " << period_s;
    EXPECT_GT(e.score, 0.9);
  }
}

TEST(Period, PrefersTheFullCycleOverTheHalfCycleStep) {
  // A strong second harmonic (the step) and a weaker fundamental (the stride).
  const int T = 240;
  Eigen::MatrixXd y(T, 2);
  for (int t = 0; t < T; ++t) {
    const double phi = kTwoPi * t / 60.0;  // 1 s cycle at 60 Hz
    y(t, 0) = 10 * std::sin(2 * phi) + 6 * std::sin(phi);
    y(t, 1) = 10 * std::cos(2 * phi) - 6 * std::cos(phi);
  }
  const PeriodEstimate e = estimate_period(y, 60.0);
  EXPECT_NEAR(e.period_frames, 60.0, 0.2);
}

TEST(Period, ShortTrialUsesAtMostThreeQuartersOfItsLength) {
  // 1.4 s run with a 0.7 s cycle: only 2 cycles, lags up to 63 frames.
  const MotionClip c = make_clip("run", Eigen::Vector2d(1.0, 0.5), 0.7, 0.0, 1.4, 10, 60.0, 0.2);
  const PeriodEstimate e = estimate_period(c.joints, 60.0);
  ASSERT_TRUE(e.periodic) << e.reason;
  EXPECT_NEAR(e.period_frames, 42.0, 0.3);
}

TEST(Period, NoiseIsNotPeriodic) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  Eigen::MatrixXd y(300, 8);
  for (int d = 0; d < 8; ++d) {
    double v = 0;
    for (int t = 0; t < 300; ++t) y(t, d) = v += n(rng);  // random walks
  }
  const PeriodEstimate e = estimate_period(y, 60.0);
  EXPECT_FALSE(e.periodic);
  EXPECT_STRNE(e.reason, "");
}

TEST(Period, ConstantAndTooShortInputsAreReported) {
  EXPECT_FALSE(estimate_period(Eigen::MatrixXd::Constant(200, 3, 5.0), 60.0).periodic);
  EXPECT_FALSE(estimate_period(Eigen::MatrixXd::Random(10, 3), 60.0).periodic);
}

TEST(MeanCycle, AveragesWholeCyclesOnThePhaseGrid) {
  const double period_frames = 50.0;
  Eigen::MatrixXd y(201, 1);
  for (int t = 0; t <= 200; ++t) y(t, 0) = std::sin(kTwoPi * t / period_frames) + (t >= 100 ? 1.0 : 0.0);
  const Eigen::MatrixXd m = mean_cycle(y, period_frames, 10);
  ASSERT_EQ(m.rows(), 10);
  for (int c = 0; c < 10; ++c) EXPECT_NEAR(m(c, 0), std::sin(kTwoPi * c / 10) + 0.5, 2e-3);  // 2 of 4 cycles offset
  EXPECT_THROW(mean_cycle(y.topRows(40), period_frames, 10), Error);
}

TEST(Alignment, RecoversAKnownShiftAndResamplesConsistently) {
  const int N = 256;
  Eigen::MatrixXd ref(N, 3);
  for (int c = 0; c < N; ++c) {
    const double phi = kTwoPi * c / N;
    ref.row(c) << std::sin(phi), std::cos(2 * phi), 0.3 * std::sin(3 * phi + 1);
  }
  for (double shift : {0.0, 0.1234, 0.5, 0.9}) {
    // cycle(u) = ref(u - shift): cycle must be read at u + shift to match ref.
    const Eigen::MatrixXd cycle = resample_cycle(ref, N, -shift);
    const double s = circular_alignment(cycle, ref);
    EXPECT_NEAR(std::remainder(s - shift, 1.0), 0.0, 1e-3) << shift;
    EXPECT_LT(test::relative_error(resample_cycle(cycle, N, s), ref), 1e-3);
  }
}

}  // namespace
}  // namespace phasecast
