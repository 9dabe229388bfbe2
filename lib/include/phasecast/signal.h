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

/// Make each channel continuous (ALGORITHM.md section 5): a frame-to-frame change
/// is first reduced by the nearest multiple of 360 degrees (a wrap), and a change
/// still larger than `max_jump_deg` (an Euler flip or a glitch) is removed, so the
/// channel continues from its previous value. Finally each channel is shifted by a
/// multiple of 360 degrees so that its mean lies in (-180, 180]. In place.
DeglitchReport unwrap_and_deglitch(Eigen::MatrixXd& frames, double max_jump_deg = 90.0);

}  // namespace phasecast
