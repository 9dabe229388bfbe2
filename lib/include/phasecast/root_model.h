/// @file
/// How the root moves over the cycle, by style: the model's root motion.
///
/// The joints' bilinear model says where the limbs are at phase phi for style w. The root
/// motion channels (root_motion.h: forward and lateral speed, yaw rate, height, pitch,
/// roll) follow the same phase and style, through a model of their own:
///
///   (1) r(phi, w) = rho_0(phi) + sum_j w_j rho_j(phi),   rho_j: C x 6, read between grid
///                                                         phases linearly
///
/// rho_0 is what every style shares: a height, say, that is the person's and not the gait's,
/// which the styles' span need not hold.
///
/// Training (training.h, fit_root_model) fits each trial's root cycle r_i(phi) by a harmonic
/// regression on the phases the joints gave its frames, then the rho_j by least squares
/// over the trials' styles w_i: min sum_i |r_i - rho_0 - sum_j w_ij rho_j|^2. Its own model,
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
  std::vector<Eigen::MatrixXd> bases;  ///< rho_0 then rho_1..rho_J, each C x kRootMotionChannels
  Eigen::VectorXd noise_var;        ///< kRootMotionChannels, the channels' units squared

  int phases() const { return bases.empty() ? 0 : static_cast<int>(bases.front().rows()); }
  /// (1) at phase `phi` (rad, any turn) for style `style` (J), into `out`
  /// (kRootMotionChannels). Allocates nothing.
  void mean(double phi, const Eigen::VectorXd& style, Eigen::Ref<Eigen::VectorXd> out) const;
  /// Throws Error naming the first fault: bases that are not J + 1 of C x 6, a non-finite
  /// value, a negative variance, axes that are not unit and orthogonal, a joint outside
  /// `joints`.
  void validate(int J, int joints) const;
};

}  // namespace phasecast
