#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "phasecast/constants.h"
#include "phasecast/estimator/cycle_memory.h"

namespace phasecast::cycle_memory_test {  // its own, so that a unity build of the tests sees no clash
namespace {

constexpr int kD = 3;

/// The person's own pose at phase phi: channel d is 10 sin(phi + d) + 5 d degrees.
Eigen::VectorXd pose(double phi) {
  Eigen::VectorXd y(kD);
  for (int d = 0; d < kD; ++d) y(d) = 10.0 * std::sin(phi + d) + 5.0 * d;
  return y;
}

/// Feed `seconds` of a 1 s cycle at `rate_hz`; returns the last time.
double walk(CycleMemory& memory, double seconds, double rate_hz, double t0 = 0.0) {
  const double omega = kTwoPi, dt = 1.0 / rate_hz;
  double t = t0;
  for (int k = 0; k * dt < seconds; ++k) {
    t = t0 + k * dt;
    memory.add(omega * t, omega, k == 0 ? 0.0 : dt, t, pose(omega * t));
  }
  return t;
}

TEST(CycleMemory, AnEmptyMemoryPullsNothing) {
  CycleMemory memory(kD, CycleMemoryConfig{});
  for (double phi : {0.0, 1.0, 6.2, -3.0, 40.0}) {
    const CycleCell cell = memory.cell(phi);
    for (int d = 0; d < kD; ++d) {
      EXPECT_EQ(cell.trust(d), 0.0f);
      EXPECT_EQ(cell.pull(d, 12.5f), 12.5f);
    }
  }
}

TEST(CycleMemory, AfterSomeCyclesItHoldsThePersonsPoseWithTheTrustOfItsVisits) {
  CycleMemoryConfig c;
  CycleMemory memory(kD, c);
  walk(memory, 12.0, 60.0);
  // Steady state: a visit per cycle (1 s), decayed by exp(-1 / memory_s) between visits:
  // N = 1 / (1 - exp(-1 / 3)) = 3.53, g = N / (N + 0.25) = 0.934.
  const double N = 1.0 / (1.0 - std::exp(-1.0 / c.memory_s)), g = N / (N + c.prior_cycles);
  for (double phi = 0.05; phi < kTwoPi; phi += 0.3) {
    const CycleCell cell = memory.cell(phi);
    const Eigen::VectorXd truth = pose(phi);
    for (int d = 0; d < kD; ++d) {
      EXPECT_NEAR(cell.trust(d), g, 0.03) << phi;
      // A pose of 0 is pulled to g T: the remembered pose T within the bins' interpolation
      // (16 bins over a 10 deg sine: a few tenths of a degree).
      EXPECT_NEAR(cell.pull(d, 0.0f) / cell.trust(d), truth(d), 0.5) << phi << " " << d;
    }
  }
}

TEST(CycleMemory, AVisitCountsOnceWhateverTheFrameRate) {
  CycleMemory slow(kD, CycleMemoryConfig{}), fast(kD, CycleMemoryConfig{});
  walk(slow, 6.0, 30.0);
  walk(fast, 6.0, 120.0);
  for (double phi = 0.1; phi < kTwoPi; phi += 0.5)
    EXPECT_NEAR(slow.cell(phi).trust(0), fast.cell(phi).trust(0), 0.02) << phi;
}

TEST(CycleMemory, AMissingChannelIsNotPulledTowardsZeroAndOneChannelCanBeForgotten) {
  CycleMemory memory(kD, CycleMemoryConfig{});
  const double omega = kTwoPi, dt = 1.0 / 60;
  for (int k = 0; k < 600; ++k) {
    Eigen::VectorXd y = pose(omega * k * dt);
    y(2) = std::numeric_limits<double>::quiet_NaN();
    memory.add(omega * k * dt, omega, k == 0 ? 0.0 : dt, k * dt, y);
  }
  const CycleCell cell = memory.cell(1.0);
  EXPECT_GT(cell.trust(0), 0.8f);
  EXPECT_EQ(cell.trust(2), 0.0f);
  EXPECT_EQ(cell.pull(2, 7.0f), 7.0f);
  memory.clear(0);
  EXPECT_EQ(memory.cell(1.0).trust(0), 0.0f);
  EXPECT_GT(memory.cell(1.0).trust(1), 0.8f);
  memory.clear();
  EXPECT_EQ(memory.cell(1.0).trust(1), 0.0f);
}

TEST(CycleMemory, AStreamWhoseClockStartsNegativeFillsAsAnyOther) {
  CycleMemory memory(kD, CycleMemoryConfig{}), shifted(kD, CycleMemoryConfig{});
  walk(memory, 5.0, 60.0, 0.0);
  walk(shifted, 5.0, 60.0, -1000.0);  // whole cycles earlier: the same phases
  for (double phi = 0.1; phi < kTwoPi; phi += 0.5) {
    EXPECT_TRUE(std::isfinite(shifted.cell(phi).trust(0)));
    EXPECT_NEAR(shifted.cell(phi).trust(0), memory.cell(phi).trust(0), 2e-3) << phi;  // phases of t = -1000 s
  }
}

}  // namespace
}  // namespace phasecast::cycle_memory_test
