/// @file
/// Per-channel signal conditioning of joint-angle sequences (T x D, degrees).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace phasecast {

/// Resample T x D frames taken at `rate_in_hz` to `rate_out_hz` by linear
/// interpolation in time. Output frame k is at time k / rate_out_hz (the first
/// frame is kept); the last output frame is the last one at or before the input's
/// end. An integer ratio (120 -> 60 Hz) therefore picks every other frame exactly.
Eigen::MatrixXd resample(const Eigen::MatrixXd& frames, double rate_in_hz, double rate_out_hz);

/// What `unwrap_and_deglitch` changed, per channel.
struct DeglitchReport {
  std::vector<int> wraps;  ///< 360-degree wraps removed, per channel
  std::vector<int> jumps;  ///< other frame-to-frame jumps > max_jump_deg removed, per channel
  int total() const;
};

/// Make each channel continuous (docs/algorithm.md, section 4). A frame-to-frame change
/// within `max_jump_deg` of a non-zero multiple of 360 degrees is a wrap and is
/// undone; any other change larger than `max_jump_deg` (an Euler flip, a glitch) is
/// replaced by the previous frame-to-frame change, so the channel continues smoothly.
/// Finally each channel is shifted by a multiple of 360 degrees so that its mean lies
/// in (-180, 180]. In place.
DeglitchReport unwrap_and_deglitch(Eigen::MatrixXd& frames, double max_jump_deg = 90.0);

}  // namespace phasecast
