/// @file
/// How the root moves over the cycle, by cadence: the model's root motion.
///
/// The joints' bilinear model says where the limbs are at phase phi for style w. The root
/// motion channels (root_motion.h: forward and lateral speed, yaw rate, height, pitch,
/// roll) follow the same phase through a model of their own, on the cadence omega (rad/s)
/// the phase filter knows:
///
///   (1) r(phi, omega) = rho_0(phi) + omega rho_1(phi) + omega^2 rho_2(phi),
///                       rho_k: C x 6, read between grid phases linearly
///
/// Speed is stride length times cadence, and the stride lengthens from a walk to a run:
/// the square. Not on the style: a held-out subject's walking speed regressed on the
/// style misses by 3.0 m/s rms, on the cadence and its square by 0.23 (docs/decisions.md).
///
/// Training (training.h, fit_root_model) fits each trial's root cycle r_i(phi) by a harmonic
/// regression on the phases the joints gave its frames, then the rho_k by least squares
/// over the trials' cadences: min sum_i |r_i - rho_0 - omega_i rho_1 - omega_i^2 rho_2|^2. Its own model,
/// not six more channels of the joints': the joints' factorisation would weigh metres per
/// second against degrees by their units, and a source without root (most) would get
/// other angles than today. `noise_var` is the frames' residual variance about (1), per
/// channel, in the channels' units squared.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "phasecast/root_motion.h"

namespace phasecast {

struct RootModel {
  RootFrame frame;                  ///< the body root and its axes
  static constexpr int kBases = 3;  ///< rho_0, rho_1, rho_2
  std::vector<Eigen::MatrixXd> bases;  ///< rho_0, rho_1, rho_2, each C x kRootMotionChannels
  Eigen::VectorXd noise_var;        ///< kRootMotionChannels, the channels' units squared

  int phases() const { return bases.empty() ? 0 : static_cast<int>(bases.front().rows()); }
  /// (1) at phase `phi` (rad, any turn) and cadence `omega_rad_s`, into `out`
  /// (kRootMotionChannels). Allocates nothing.
  void mean(double phi, double omega_rad_s, Eigen::Ref<Eigen::VectorXd> out) const;
  /// Throws Error naming the first fault: bases that are not kBases of C x 6, a non-finite
  /// value, a negative variance, axes that are not unit and orthogonal, a joint outside
  /// `joints`.
  void validate(int joints) const;
};

}  // namespace phasecast
