#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "phasecast/estimator/change_detector.h"
#include "phasecast/estimator/lock_stability.h"

namespace phasecast {
namespace {

ChangeConfig median_watcher(int frames) {
  ChangeConfig c;
  c.frames = frames;
  c.quantile = 0.5;  // the thresholds as stated: kChangeRatio and kChangeFloor at the median
  return c;
}

/// Feed `frames` frames at `level`, dt_s apart; true if any fired.
bool feed(ChangeDetector& det, double level, int frames, double dt_s = 1.0 / 60) {
  bool fired = false;
  for (int i = 0; i < frames; ++i) {
    det.observe(level);
    fired = det.fired() || fired;
    det.follow(dt_s);
  }
  return fired;
}

TEST(ChangeDetector, ASuddenRiseOverTheLongRunLevelFires) {
  ChangeDetector det(median_watcher(4), 8.0);
  EXPECT_FALSE(feed(det, 0.67, 120));  // two seconds of a fitting track: the long run near 0.71
  // Three times the long run and above the floor (1.5): fires once the window's (upper)
  // median has it, at the second frame of four.
  det.observe(3.0);
  EXPECT_FALSE(det.fired());
  det.observe(3.0);
  EXPECT_TRUE(det.fired());
}

TEST(ChangeDetector, ARiseBelowTheFloorOrASlowRiseDoesNot) {
  ChangeDetector det(median_watcher(4), 8.0);
  feed(det, 0.3, 120);
  EXPECT_FALSE(feed(det, 1.4, 4));  // over 3x the long run (0.39), but under kChangeFloor
  ChangeDetector slow(median_watcher(4), 8.0);
  bool fired = false;
  for (int i = 0; i < 600; ++i) fired = feed(slow, 0.7 + 0.01 * i, 1) || fired;  // the long run follows
  EXPECT_FALSE(fired);
}

TEST(ChangeDetector, OneWildFrameDoesNotFireAndWeighsAsAFrameAtTheGate) {
  ChangeDetector wild(median_watcher(4), 8.0);
  feed(wild, 0.67, 120);
  ChangeDetector at_gate = wild;
  EXPECT_FALSE(feed(wild, 1e6, 1));  // a corrupt frame is one of the window's four
  EXPECT_FALSE(feed(at_gate, 8.0, 1));
  // What follows sees the same long run: the wild frame added no more than the gate.
  for (double level = 1.6; level < 4.0; level += 0.05) {
    ChangeDetector a = wild, b = at_gate;
    EXPECT_EQ(feed(a, level, 3), feed(b, level, 3)) << level;
  }
}

TEST(ChangeDetector, RestartEmptiesTheWindowAndResetForgetsTheLongRun) {
  ChangeDetector det(median_watcher(3), 8.0);
  feed(det, 0.5, 120);
  det.observe(5.0);
  EXPECT_FALSE(det.fired());
  det.restart();  // a new track: its window starts empty, so the next two cannot fire
  det.observe(5.0);
  EXPECT_FALSE(det.fired());
  det.observe(5.0);
  EXPECT_FALSE(det.fired());
  det.observe(5.0);
  EXPECT_TRUE(det.fired());
  det.reset();  // the long run back to 1 (a fitting frame's median |z| is 0.67)
  EXPECT_FALSE(feed(det, 2.9, 3));
  det.reset();
  EXPECT_TRUE(feed(det, 3.5, 3));
}

TEST(ChangeDetector, AtAnotherQuantileTheThresholdsScaleWithIt) {
  ChangeConfig c = median_watcher(3);
  c.quantile = 0.75;  // |N(0, 1)|'s 0.75-quantile is 1.71x its median: the floor is 2.56
  ChangeDetector median(median_watcher(3), 8.0), upper(c, 8.0);
  feed(median, 0.5, 120);
  feed(upper, 0.5, 120);
  ChangeDetector m = median, u = upper;
  EXPECT_TRUE(feed(m, 2.2, 3));   // above the median's floor (1.5) and 3x its long run
  EXPECT_FALSE(feed(u, 2.2, 3));  // 3x the long run too, but under the scaled floor
  median.reset();
  upper.reset();
  EXPECT_TRUE(feed(median, 4.0, 3));  // over 3x a fitting frame's level...
  EXPECT_FALSE(feed(upper, 4.0, 3));  // ...which at 0.75 is 1.71x higher
  upper.reset();
  EXPECT_TRUE(feed(upper, 6.0, 3));
}

TEST(LockStability, UnstableAfterEnoughReinitialisationsWithinTheWindowUntilQuiet) {
  StabilityConfig c;
  c.reinits = 3;
  LockStability s(c);
  s.note(0.0);
  s.note(0.8);
  EXPECT_FALSE(s.unstable(0.9));
  s.note(1.6);
  EXPECT_TRUE(s.unstable(1.7));
  EXPECT_TRUE(s.unstable(1.6 + LockStability::kHoldS - 0.01));
  EXPECT_FALSE(s.unstable(1.6 + LockStability::kHoldS + 0.01));  // quiet for kHoldS
  s.note(5.0);  // the three latest span 0.8 .. 5.0: beyond the window
  EXPECT_FALSE(s.unstable(5.1));
  s.reset();
  EXPECT_FALSE(s.unstable(5.1));
}

}  // namespace
}  // namespace phasecast
