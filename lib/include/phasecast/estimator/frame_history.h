/// @file
/// The stream's recent frames, for re-acquiring the phase and speed on them and for the
/// forecast's current pose: each frame with its time and the phase the filter gave it.
#pragma once

#include <Eigen/Core>
#include <limits>

#include "phasecast/ring.h"

namespace phasecast {

class FrameHistory {
 public:
  FrameHistory(int channels, int capacity)
      : y_(channels, capacity), t_s_(capacity), phi_(capacity), ring_(capacity) {
    phi_.setConstant(kNotUpdated);
  }

  void clear() { ring_.clear(); }
  int size() const { return ring_.size(); }

  /// A frame at t_s (D, degrees; NaN unobserved); its phase is unknown until set_latest_phase.
  void push(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
    const int slot = ring_.push();
    y_.col(slot) = y;
    t_s_(slot) = t_s;
    phi_(slot) = kNotUpdated;
  }
  /// The filter's phase after the latest frame (rad).
  void set_latest_phase(double phi) { phi_(ring_.back(1)) = phi; }

  /// The frame `back` frames ago (1: the latest), 1 <= back <= size(): values, time, phase
  /// (NaN where the filter did not take it).
  auto frame(int back) const { return y_.col(ring_.back(back)); }
  double time_s(int back) const { return t_s_(ring_.back(back)); }
  double phase(int back) const { return phi_(ring_.back(back)); }

  /// How many of the latest frames lie within `seconds` of t_s.
  int frames_within(double t_s, double seconds) const {
    int n = 0;
    while (n < size() && t_s - time_s(n + 1) <= seconds) ++n;
    return n;
  }

 private:
  static constexpr double kNotUpdated = std::numeric_limits<double>::quiet_NaN();
  Eigen::MatrixXd y_;  // D x H
  Eigen::VectorXd t_s_, phi_;
  RingIndex ring_;
};

}  // namespace phasecast
