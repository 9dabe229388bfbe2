#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "model_fixture.h"
#include "phasecast/estimator/measurement.h"

namespace phasecast {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The synthetic model's pose at one phase, and a Measurement over R = 4 deg^2.
struct Fixture {
  std::shared_ptr<const Model> model = test::synthetic_model();
  BasisTable table{*model};
  int D = model->channel_count();
  Eigen::VectorXd style = model->mean_style, offset = Eigen::VectorXd::LinSpaced(D, -2.0, 2.0);
  Eigen::VectorXd floor = Eigen::VectorXd::Constant(D, 4.0);
  double phase = 1.3;

  Eigen::VectorXd pose() const {
    Eigen::VectorXd mu(D), dmu(D);
    table.mean(phase, style, mu, dmu);
    return mu + offset;
  }
  MeasurementConfig config(double robust_scale_sd = 3.0) const { return {robust_scale_sd, 0.75, 2.0}; }
  FrameLevel linearise(Measurement& m, const Eigen::VectorXd& y, double info = 1.0) const {
    return m.linearise(y, table, phase, 0.0, style, offset, info);
  }
};

TEST(Measurement, ResidualsAreTheFrameMinusThePoseAndNormalisedBySqrtR) {
  Fixture f;
  Measurement m(f.config(), f.floor);
  Eigen::VectorXd y = f.pose() + Eigen::VectorXd::LinSpaced(f.D, -1.0, 1.0);
  y(3) = kNaN;  // not observed
  f.linearise(m, y);
  for (int d = 0; d < f.D; ++d) {
    const double r = d == 3 ? 0.0 : y(d) - f.pose()(d);
    EXPECT_NEAR(m.residual_deg()(d), r, 1e-9) << d;
    EXPECT_NEAR(m.normalised()(d), r / 2.0, 1e-9) << d;  // P_phiphi = 0: z = r / sqrt(R)
    EXPECT_EQ(m.seen()[d], d == 3 ? 0.0 : 1.0) << d;
  }
  EXPECT_EQ(m.precision()(3), 0.0);  // an unobserved channel carries no information
}

TEST(Measurement, TheLevelsAreTheMedianAndTheChangeQuantileOfTheAbsoluteResiduals) {
  Fixture f;
  Measurement m(f.config(), f.floor);
  // |z| = 0, 0.5, 1, ... over the D = 12 channels: median (upper) 3.0, 0.75 quantile 4.5.
  Eigen::VectorXd y = f.pose() + Eigen::VectorXd::LinSpaced(f.D, 0.0, f.D - 1.0);
  const FrameLevel level = f.linearise(m, y);
  EXPECT_DOUBLE_EQ(level.median_abs_z, 3.0);
  EXPECT_DOUBLE_EQ(level.change_abs_z, 4.5);
}

TEST(Measurement, AnOutlyingChannelIsDownWeightedAndWithoutRobustWeightsItIsNot) {
  Fixture f;
  Measurement robust(f.config(), f.floor), plain(f.config(0.0), f.floor);
  Eigen::VectorXd y = f.pose() + Eigen::VectorXd::Constant(f.D, 0.5);
  y(5) += 60.0;  // 30 sd out
  f.linearise(robust, y);
  f.linearise(plain, y);
  EXPECT_LT(robust.precision()(5), 0.01 * robust.precision()(0));
  EXPECT_NEAR(robust.precision()(0), 0.25 / (1.0 + 0.0625 / 9.0), 1e-12);  // Cauchy weight / R, z = 0.25, c = 3
  EXPECT_DOUBLE_EQ(plain.precision()(5), 0.25);  // 1 / R
}

TEST(Measurement, TheFiltersPrecisionIsScaledByTheFramesInformation) {
  Fixture f;
  Measurement m(f.config(), f.floor);
  const Eigen::VectorXd y = f.pose() + Eigen::VectorXd::Constant(f.D, 1.0);
  f.linearise(m, y, 0.5);
  EXPECT_LT((m.filter_precision() - 0.5 * m.precision()).cwiseAbs().maxCoeff(), 1e-15);
  f.linearise(m, y, 1.0);
  EXPECT_EQ(&m.filter_precision(), &m.precision());
}

TEST(Measurement, TheAdaptedNoiseFollowsTheSquaredInnovationsAboveItsFloorAndResets) {
  Fixture f;
  Measurement m(f.config(), f.floor);
  Eigen::VectorXd y = f.pose() + Eigen::VectorXd::Constant(f.D, 6.0);  // r^2 = 36 > R = 4
  y(0) = f.pose()(0);                                                    // r = 0: stays at the floor
  y(1) = kNaN;                                                           // unobserved: keeps its R
  for (int i = 0; i < 600; ++i) {  // 10 s of frames at 60 Hz, time constant 2 s
    f.linearise(m, y);
    m.adapt_noise(y, 1.0 / 60);
  }
  EXPECT_NEAR(m.noise_deg2()(2), 36.0, 0.5);
  EXPECT_DOUBLE_EQ(m.noise_deg2()(0), 4.0);
  EXPECT_DOUBLE_EQ(m.noise_deg2()(1), 4.0);
  m.reset();
  EXPECT_EQ(m.noise_deg2(), f.floor);
}

TEST(Measurement, OneWildFrameMovesTheAdaptedNoiseByAtMostTheCap) {
  Fixture f;
  Measurement m(f.config(), f.floor);
  Eigen::VectorXd y = f.pose() + Eigen::VectorXd::Constant(f.D, 1e6);
  f.linearise(m, y);
  m.adapt_noise(y, 1.0 / 60);
  const double a = 1.0 / 120;  // dt / r_adapt_s
  EXPECT_NEAR(m.noise_deg2()(0), 4.0 + a * (Measurement::kMaxSquaredMissRatio * 4.0 - 4.0), 1e-9);
}

}  // namespace
}  // namespace phasecast
