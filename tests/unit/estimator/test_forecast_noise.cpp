#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "phasecast/estimator/forecast_noise.h"

namespace phasecast::forecast_noise_test {  // its own, so that a unity build of the tests sees no clash
namespace {

constexpr int kD = 3;
constexpr double kDt = 1.0 / 60;
const float kNaN = std::numeric_limits<float>::quiet_NaN();

/// An empty cycle memory's cell: no pull.
struct NoMemory {
  std::vector<float> zero = std::vector<float>(kD, 0.0f);
  CycleCell cell() const { return {zero.data(), zero.data(), zero.data(), zero.data(), 0.0f}; }
};

TEST(ForecastNoise, StartsAtTheModelsRAndFollowsTheSquaredMisses) {
  ForecastNoise noise(kD, 0.5, 0.1, 60.0);
  const Eigen::VectorXd r_model = Eigen::Vector3d(4.0, 9.0, 1.0);
  noise.restart(r_model);
  EXPECT_EQ(noise.variance_deg2(), r_model.cast<float>());
  const NoMemory none;
  const double seen[kD] = {1.0, 1.0, 0.0}, y0[kD] = {2.0, 1.0, 0.0}, mu[kD] = {0.0, 0.0, 50.0};
  const float held[kD] = {kNaN, kNaN, kNaN};
  for (int k = 0; k < 600; ++k) noise.update(kDt, seen, y0, mu, none.cell(), held, 0.0f);
  EXPECT_NEAR(noise.variance_deg2()(0), 4.0, 1e-4);  // misses of 2 deg: 4 deg^2
  EXPECT_NEAR(noise.variance_deg2()(1), 1.0, 1e-4);  // from 9 down to 1
  EXPECT_EQ(noise.variance_deg2()(2), 1.0f);         // never observed: the model's
}

TEST(ForecastNoise, TheFirstFramesReplaceTheModelsRAtOnce) {
  ForecastNoise noise(kD, 0.5, 0.1, 60.0);
  noise.restart(Eigen::Vector3d::Constant(1.0));
  const NoMemory none;
  const double seen[kD] = {1.0, 1.0, 1.0}, y0[kD] = {5.0, 5.0, 5.0}, mu[kD] = {0.0, 0.0, 0.0};
  const float held[kD] = {kNaN, kNaN, kNaN};
  noise.update(kDt, seen, y0, mu, none.cell(), held, 0.0f);
  // The model's R is worth one frame at the model's rate and so is the miss (25 deg^2,
  // within the cap of 100 R): the frame's share is a / (n + a (1 - n)) with a = n = 1 / 30,
  // 30 / 59, about half.
  EXPECT_NEAR(noise.variance_deg2()(0), 1.0 + 30.0 / 59.0 * (25.0 - 1.0), 1e-4);
}

TEST(ForecastNoise, TheMissIsTheHeldPosesWhileTheForecastHoldsAndNeverBelowTheFloor) {
  ForecastNoise noise(kD, 0.5, 0.1, 60.0);
  noise.restart(Eigen::Vector3d::Constant(100.0));
  const NoMemory none;
  const double seen[kD] = {1.0, 1.0, 1.0}, y0[kD] = {3.0, 3.0, 3.0}, mu[kD] = {40.0, 40.0, 40.0};
  const float held[kD] = {3.0f, kNaN, 3.0f};  // channel 1's held pose unknown: the model's miss
  for (int k = 0; k < 600; ++k) noise.update(kDt, seen, y0, mu, none.cell(), held, 1.0f);
  EXPECT_FLOAT_EQ(noise.variance_deg2()(0), 0.01f);  // held exactly: the floor, 0.1 deg squared
  EXPECT_NEAR(noise.variance_deg2()(1), 37.0 * 37.0, 1.0);
}

}  // namespace
}  // namespace phasecast::forecast_noise_test
