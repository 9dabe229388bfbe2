/// @file
/// Change detection (beyond the paper): a sudden rise of the innovation level, as a walk
/// turns into a run or another person steps in, asks the estimator to re-acquire.
#pragma once

#include <Eigen/Core>

#include "phasecast/ring.h"

namespace phasecast {

struct ChangeConfig {
  bool enabled = true;    ///< re-initialise on a sudden rise of the innovation level
  int frames = 4;         ///< frames in the short-term level (their median)
  double quantile = 0.75; ///< quantile over channels of |z| the detector watches: it sees a change
                          ///< confined to some channels (walk -> run moves mostly the legs) yet
                          ///< ignores a few bad ones; the thresholds are stated for the median
};

/// The short-term level (the median over the last `frames` frames of each frame's
/// quantile of |z|) against its long-run value, a discounted mean of time constant
/// kLongRunS: a change when the short-term level exceeds kChangeRatio times the long-run
/// one and kChangeFloor (both stated at the median of |z| and scaled to the quantile).
class ChangeDetector {
 public:
  static constexpr double kChangeRatio = 3.0;  ///< short-term / long-run level that signals a change
  static constexpr double kChangeFloor = 1.5;  ///< and the least short-term level, at the median of |z|
  static constexpr double kLongRunS = 1.0;     ///< time constant of the long-run level, s

  /// gate_level: the frame gate (median |z|), which caps what a frame adds to the long run.
  ChangeDetector(const ChangeConfig& config, double gate_level);

  /// Forget everything: the long-run level back to that of a frame that fits.
  void reset();
  /// A new track: the short-term frames start afresh, the long-run level carries on.
  void restart() { levels_.clear(); }

  /// The frame's level: the configured quantile of |z| over its observed channels.
  void observe(double level) { level_ = level; }
  double level() const { return level_; }
  /// Push the frame's level into the short-term window; true on a change.
  bool fired();
  /// Move the long-run level towards the frame's (capped at the gate), dt_s after the last.
  void follow(double dt_s);

 private:
  Ring<double> levels_;
  Eigen::VectorXd sorted_;  // work space for the median
  double level_ = 0.0, long_level_ = 1.0;
  double floor_, cap_, start_;  // kChangeFloor, the gate, and a fitting frame's level, at the quantile
};

}  // namespace phasecast
