#include <gtest/gtest.h>

#include "phasecast/error.h"
#include "phasecast/signal.h"

namespace phasecast {
namespace {

Eigen::MatrixXd ramp(int T, int D) {
  Eigen::MatrixXd m(T, D);
  for (int t = 0; t < T; ++t)
    for (int d = 0; d < D; ++d) m(t, d) = t * (d + 1.0);
  return m;
}

TEST(Resample, HalvingTheRatePicksEveryOtherFrame) {
  const Eigen::MatrixXd in = ramp(11, 3);
  const Eigen::MatrixXd out = resample(in, 120.0, 60.0);
  ASSERT_EQ(out.rows(), 6);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(out.row(k), in.row(2 * k));
}

TEST(Resample, EvenFrameCountDropsTheUnpairedLastFrame) {
  EXPECT_EQ(resample(ramp(10, 1), 120.0, 60.0).rows(), 5);  // frames 0,2,4,6,8
}

TEST(Resample, NonIntegerRatioInterpolatesLinearlyInTime) {
  const Eigen::MatrixXd in = ramp(121, 2);  // value = t * (d + 1): linear, so exact
  const Eigen::MatrixXd out = resample(in, 120.0, 50.0);
  ASSERT_EQ(out.rows(), 51);
  for (int k = 0; k < out.rows(); ++k) {
    EXPECT_NEAR(out(k, 0), k * 2.4, 1e-9);
    EXPECT_NEAR(out(k, 1), k * 4.8, 1e-9);
  }
}

TEST(Resample, UpsamplingKeepsTheEnds) {
  const Eigen::MatrixXd out = resample(ramp(3, 1), 60.0, 120.0);
  ASSERT_EQ(out.rows(), 5);
  EXPECT_DOUBLE_EQ(out(1, 0), 0.5);
  EXPECT_DOUBLE_EQ(out(4, 0), 2.0);
}

TEST(Resample, RejectsNonPositiveRates) {
  EXPECT_THROW(resample(ramp(3, 1), 0.0, 60.0), Error);
  EXPECT_THROW(resample(ramp(3, 1), 120.0, -1.0), Error);
}

TEST(Deglitch, RemovesWrapsFlipsAndRecentresTheMean) {
  Eigen::MatrixXd m(8, 3);
  // ch0: smooth ramp crossing +180 and wrapping to -180 (a 360 wrap)
  // ch1: an Euler flip: +180 jump from frame 3 on
  // ch2: a single-frame glitch of -150 at frame 5
  const double ch0[] = {170, 175, 179, -177, -173, -170, -168, -165};
  const double ch1[] = {10, 11, 12, 193, 194, 195, 196, 197};
  const double ch2[] = {0, 1, 2, 3, 4, -146, 6, 7};
  for (int t = 0; t < 8; ++t) m.row(t) << ch0[t], ch1[t], ch2[t];
  const DeglitchReport r = unwrap_and_deglitch(m, 90.0);
  EXPECT_EQ(r.wraps[0], 1);
  EXPECT_EQ(r.jumps[1], 1);
  EXPECT_EQ(r.jumps[2], 2);
  EXPECT_EQ(r.total(), 4);
  // ch0 continuous; its mean (~183) brought back into (-180, 180].
  for (int t = 1; t < 8; ++t) EXPECT_LT(std::abs(m(t, 0) - m(t - 1, 0)), 10.0);
  EXPECT_GT(m.col(0).mean(), -180.0);
  EXPECT_LE(m.col(0).mean(), 180.0);
  EXPECT_NEAR(m(3, 0) - m(2, 0), 4.0, 1e-12);
  EXPECT_NEAR(m(3, 1), 13.0, 1e-12);  // the flip is removed: continues at 1 deg/frame
  EXPECT_NEAR(m(7, 1), 17.0, 1e-12);
  EXPECT_NEAR(m(5, 2), 5.0, 1e-12);  // the glitch frame is bridged
  EXPECT_NEAR(m(6, 2), 6.0, 1e-12);
}

TEST(Deglitch, LeavesSmoothChannelsAlone) {
  Eigen::MatrixXd m = ramp(20, 2);
  const Eigen::MatrixXd before = m;
  EXPECT_EQ(unwrap_and_deglitch(m).total(), 0);
  EXPECT_EQ(m, before);
}

TEST(Deglitch, FarWrappedChannelIsRecentred) {
  Eigen::MatrixXd m(3, 1);
  m << -787, -786, -785;  // like 08_01's rthumb.rz
  unwrap_and_deglitch(m);
  EXPECT_NEAR(m(0, 0), -67.0, 1e-12);
}

}  // namespace
}  // namespace phasecast
