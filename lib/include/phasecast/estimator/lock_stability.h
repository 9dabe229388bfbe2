/// @file
/// Whether the track keeps its lock: re-initialisations (changes, relocks) that come
/// again and again mean the motion is not one the model describes (a kick, a cartwheel).
#pragma once

#include "phasecast/ring.h"

namespace phasecast {

struct StabilityConfig {
  int reinits = 3;  ///< this many re-initialisations within kWindowS make the track unstable (status `lost`)
};

class LockStability {
 public:
  static constexpr double kWindowS = 2.0;  ///< the window the re-initialisations fall within, s
  static constexpr double kHoldS = 0.5;    ///< unstable until this long has passed without another, s

  explicit LockStability(const StabilityConfig& config) : times_(config.reinits) {}

  void reset() { times_.clear(); }
  /// A re-initialisation at t_s.
  void note(double t_s) { times_.push(t_s); }
  /// The last `reinits` re-initialisations fell within kWindowS, the latest within kHoldS of now_s.
  bool unstable(double now_s) const {
    if (!times_.full()) return false;
    const double oldest = times_.oldest_when_full(), newest = times_.back(1);
    return newest - oldest <= kWindowS && now_s - newest <= kHoldS;
  }

 private:
  Ring<double> times_;
};

}  // namespace phasecast
