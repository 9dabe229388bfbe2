#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "model_fixture.h"
#include "phasecast/estimator/forecaster.h"

namespace phasecast::forecaster_test {  // its own, so that a unity build of the tests sees no clash
namespace {

/// A state with nothing learned about the person: an empty memory, no carry, no hold.
struct Fixture {
  std::shared_ptr<const Model> model = test::synthetic_model();
  std::shared_ptr<const BasisTable> table = std::make_shared<const BasisTable>(*model);
  int D = model->channel_count();
  Eigen::VectorXd style = model->mean_style, offset = Eigen::VectorXd::LinSpaced(D, -3.0, 3.0);
  Eigen::VectorXd r = Eigen::VectorXd::Constant(D, 4.0);
  Eigen::VectorXd pose = Eigen::VectorXd::Constant(D, std::numeric_limits<double>::quiet_NaN());
  CycleMemory memory{D, CycleMemoryConfig{}};
  ResidualCarry carry{D, CarryConfig{}, model->rate_hz};

  ForecastState state() {
    ForecastState s;
    s.phase_rad = 1.0;
    s.omega_rad_s = 6.0;
    s.covariance << 0.2, 0.0, 0.0, 0.01;
    s.style = &style;
    s.offset_deg = &offset;
    s.filter_r_deg2 = &r;
    s.current_pose_deg = pose.data();
    s.carry = &carry;
    s.memory = &memory;
    return s;
  }
};

TEST(Forecaster, TheMeanIsTheModelsPoseAtThePropagatedPhasePlusTheOffset) {
  Fixture f;
  Forecaster forecaster(f.table, {0.0, 0.0}, 0.5);
  Forecast out;
  forecaster.forecast(f.state(), 30, 1.0 / 60, out);
  ASSERT_EQ(out.mean.cols(), 30);
  Eigen::VectorXf mu(f.D), dmu(f.D);
  for (int k = 1; k <= 30; k += 29) {
    f.table->mean(1.0 + 6.0 * k / 60.0, f.style, mu.data(), dmu.data());
    // No current pose is observed, so nothing is shrunk towards it.
    EXPECT_LT((out.mean.col(k - 1) - (mu + f.offset.cast<float>())).cwiseAbs().maxCoeff(), 1e-3) << k;
  }
}

TEST(Forecaster, TheSpreadGrowsWithThePhasesUncertaintyAndHoldsRAtLeast) {
  Fixture f;
  Forecaster still(f.table, {0.0, 0.0}, 0.0), wandering(f.table, {1.0, 0.5}, 0.0);
  Forecast a, b;
  still.forecast(f.state(), 30, 1.0 / 60, a);
  wandering.forecast(f.state(), 30, 1.0 / 60, b);
  EXPECT_GE(a.std.minCoeff(), 2.0f - 1e-4f);  // sqrt(R) = 2 deg: the noise alone
  EXPECT_GT(b.std.col(29).mean(), a.std.col(29).mean());  // more process noise: a wider band
  EXPECT_GT(a.std.col(29).mean(), a.std.col(0).mean());   // further ahead: a wider band
}

TEST(Forecaster, AnUnseenPhasesMoveFromTheCurrentPoseIsShrunkAndTheHoldPullsToTheHeldPose) {
  Fixture f;
  f.pose.setZero();  // the current pose, observed
  Forecaster plain(f.table, {0.0, 0.0}, 0.0), shrunk(f.table, {0.0, 0.0}, 1.0);
  Forecast a, b;
  plain.forecast(f.state(), 30, 1.0 / 60, a);
  shrunk.forecast(f.state(), 30, 1.0 / 60, b);
  // m = mu - 0 taken back by (1 - g) var / (var + m^2), g = 0 with the memory empty.
  const Eigen::ArrayXf m = a.mean.col(29).array(), var = a.std.col(29).array().square();
  EXPECT_LT((b.mean.col(29).array() - (m - m * var / (var + m * m))).abs().maxCoeff(), 1e-3);
  // A full hold: the held pose exactly, where it is observed.
  Eigen::VectorXf held = Eigen::VectorXf::Constant(f.D, 7.0f);
  held(0) = std::numeric_limits<float>::quiet_NaN();
  ForecastState s = f.state();
  s.held_deg = held.data();
  s.hold_weight = 1.0f;
  Forecast h;
  plain.forecast(s, 30, 1.0 / 60, h);
  EXPECT_EQ(h.mean(1, 29), 7.0f);
  EXPECT_EQ(h.mean(0, 29), a.mean(0, 29));  // unobserved in the held pose: the forecast's own
}

}  // namespace
}  // namespace phasecast::forecaster_test
