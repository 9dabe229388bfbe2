#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "phasecast/estimator/residual_carry.h"

namespace phasecast::residual_carry_test {  // its own, so that a unity build of the tests sees no clash
namespace {

constexpr int kD = 8;

/// Feed `frames` residuals e_t = rho e_{t-1} + noise (per channel) at 60 frames per second.
void feed_ar1(ResidualCarry& carry, double rho, int frames, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.0f, 1.0f);
  Eigen::VectorXf e = Eigen::VectorXf::Zero(kD);
  const auto innovation_sd = static_cast<float>(std::sqrt(1.0 - rho * rho));
  for (int k = 0; k < frames; ++k) {
    for (int d = 0; d < kD; ++d) e(d) = static_cast<float>(rho) * e(d) + innovation_sd * n(rng);
    carry.note_interval(1.0 / 60);
    carry.next_residual() = e;
    carry.commit(1.0 / 60);
  }
}

TEST(ResidualCarry, LearnsTheRegressionOfTheResidualOnItsPast) {
  ResidualCarry carry(kD, CarryConfig{}, 60.0);
  feed_ar1(carry, 0.95, 3000);
  // An AR(1) residual: the regression at lag k is rho^k (within the estimate's noise:
  // 2 s of memory, 8 channels pooled).
  for (int lag : {1, 5, 10, 20, 30}) EXPECT_NEAR(carry.carry(lag), std::pow(0.95, lag), 0.12) << lag;
  EXPECT_FLOAT_EQ(carry.carry(0.0), 1.0f);  // the residual itself
  EXPECT_EQ(carry.carry(31.0), 0.0f);       // beyond the lags learned (0.5 s at 60 frames per second)
  const float mid = carry.carry(4.5);
  EXPECT_NEAR(mid, 0.5f * (carry.carry(4.0) + carry.carry(5.0)), 1e-6f);  // linear between lags
}

TEST(ResidualCarry, AnUncorrelatedResidualIsNotCarried) {
  ResidualCarry carry(kD, CarryConfig{}, 60.0);
  feed_ar1(carry, 0.0, 3000);
  for (int lag : {1, 10, 30}) EXPECT_NEAR(carry.carry(lag), 0.0, 0.12) << lag;
}

TEST(ResidualCarry, TheLagsFollowTheStreamsFrameInterval) {
  ResidualCarry carry(kD, CarryConfig{}, 60.0);
  EXPECT_DOUBLE_EQ(carry.frame_interval_s(), 1.0 / 60);  // the model's, until the stream shows its own
  for (int k = 0; k < 9; ++k) carry.note_interval(1.0 / 30);
  EXPECT_DOUBLE_EQ(carry.frame_interval_s(), 1.0 / 30);
  carry.note_interval(0.5);  // one dropped stretch is an outlier of the median
  EXPECT_DOUBLE_EQ(carry.frame_interval_s(), 1.0 / 30);
  feed_ar1(carry, 0.9, 10);
  carry.note_interval(1.0 / 30);
  for (int k = 0; k < 9; ++k) carry.note_interval(1.0 / 30);
  EXPECT_EQ(carry.carry(16.0), 0.0f);  // 0.5 s at 30 frames per second is 15 lags
}

TEST(ResidualCarry, ARestartForgetsTheResidualsAndAResetEverything) {
  ResidualCarry carry(kD, CarryConfig{}, 60.0);
  EXPECT_EQ(carry.latest(), nullptr);
  feed_ar1(carry, 0.95, 600);
  ASSERT_NE(carry.latest(), nullptr);
  const float beta = carry.carry(5.0);
  carry.restart();
  EXPECT_EQ(carry.latest(), nullptr);
  EXPECT_EQ(carry.carry(5.0), beta);  // the regression is the stream's, not the track's
  carry.reset();
  EXPECT_EQ(carry.carry(5.0), 0.0f);
}

}  // namespace
}  // namespace phasecast::residual_carry_test
