#include <gtest/gtest.h>

#include <cmath>

#include "phasecast/estimator/frame_history.h"

namespace phasecast {
namespace {

TEST(FrameHistory, KeepsTheLatestFramesWithTheirTimesAndPhases) {
  FrameHistory history(4, 3);
  for (int k = 0; k < 5; ++k) {
    const Eigen::VectorXd y = Eigen::VectorXd::LinSpaced(4, k, -k);  // k, ..., -k
    history.push(0.1 * k, y);
    if (k % 2 == 0) history.set_latest_phase(1.5 * k);
  }
  ASSERT_EQ(history.size(), 3);
  EXPECT_EQ(history.frame(1)(0), 4.0);
  EXPECT_EQ(history.frame(3)(3), -2.0);
  EXPECT_DOUBLE_EQ(history.time_s(2), 0.3);
  EXPECT_EQ(history.phase(1), 6.0);
  EXPECT_TRUE(std::isnan(history.phase(2)));  // the filter did not take frame 3
  EXPECT_EQ(history.frames_within(0.4, 0.15), 2);
  EXPECT_EQ(history.frames_within(0.4, 10.0), 3);
  history.clear();
  EXPECT_EQ(history.size(), 0);
  EXPECT_EQ(history.frames_within(0.4, 10.0), 0);
}

}  // namespace
}  // namespace phasecast
