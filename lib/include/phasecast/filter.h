/// @file
/// Extended Kalman filter over the phase state x = [omega, phi] (paper eq. 1, 17-23).
///
/// omega is the angular velocity (rad/s), phi the phase (rad, kept in [0, 2 pi)).
/// Transition over dt seconds: omega' = omega, phi' = phi + omega dt, i.e.
/// A = [[1, 0], [dt, 1]] (the paper prints [0 1; 1 1], a typo), with process noise
/// Q(dt) = dt diag(q_omega, q_phase). The observation is D joint angles whose mean
/// depends on phi only, so the Jacobian H (D x 2) has a zero omega column and
/// dh/dphi as its phase column; with a diagonal R the update is done in information
/// form (a 2 x 2 inverse instead of D x D).
#pragma once

#include <Eigen/Core>

#include "phasecast/constants.h"

namespace phasecast {

/// Transition noise as spectral densities (rad^2/s^3 for omega, rad^2/s for phi).
struct ProcessNoise {
  double q_omega = 0.0;
  double q_phase = 0.0;
};


/// P propagated over dt seconds (eq. 18): A P A^T + Q(dt), A = [[1, 0], [dt, 1]].
Eigen::Matrix2d propagate_covariance(const Eigen::Matrix2d& P, double dt_s, const ProcessNoise& noise);

/// The measurement update in information form (eq. 20-23) for a Jacobian whose omega
/// column is zero: a = sum_d h_d^2 / R_d and b = sum_d h_d r_d / R_d over the observed
/// channels (h = dh/dphi, r the innovation).
struct PhasePosterior {
  Eigen::Matrix2d covariance;  ///< (P^-1 + H^T R^-1 H)^-1, as inverted (not yet symmetrised)
  Eigen::Vector2d dx;          ///< the state's step [d omega, d phi] = covariance H^T R^-1 r
};
PhasePosterior information_update(const Eigen::Matrix2d& P_prior, double a, double b);

class PhaseEkf {
 public:
  PhaseEkf() = default;

  /// Start from omega (rad/s), phi (rad, any value: wrapped) and covariance P (2 x 2,
  /// order [omega, phi]).
  void reset(double omega, double phi, const Eigen::Matrix2d& covariance);

  double omega() const { return omega_; }
  double phase() const { return phi_; }
  const Eigen::Matrix2d& covariance() const { return P_; }

  /// Propagate by dt seconds (dt >= 0): x = A x, P = A P A^T + Q(dt).
  void predict(double dt_s, const ProcessNoise& noise);

  /// Measurement update with the innovation r = y - h(phi) (D, degrees), the phase
  /// column of the Jacobian dh/dphi (D, degrees/rad) and the inverse observation
  /// variances r_inv (D, 1/degrees^2; 0 leaves a channel out, e.g. unobserved).
  /// Returns the number of channels used; with none, the state is left untouched.
  int correct(const Eigen::Ref<const Eigen::VectorXd>& innovation, const Eigen::Ref<const Eigen::VectorXd>& dh_dphi,
              const Eigen::Ref<const Eigen::VectorXd>& r_inv);

  /// Keep omega within [lo, hi] rad/s (docs/algorithm.md, section 4: an unconstrained EKF
  /// can drive omega negative after a walk -> run switch).
  void clamp_omega(double lo, double hi);

 private:
  double omega_ = 0.0;
  double phi_ = 0.0;
  Eigen::Matrix2d P_ = Eigen::Matrix2d::Identity();
};

/// phi wrapped into [0, 2 pi) by fmod (any phase, however many turns out).
double wrap_phase_far(double phi);

/// phi wrapped into [0, 2 pi). Inline for the usual case on the hot paths (a prediction
/// or forecast step: at most one turn out), which every forecast step takes.
inline double wrap_phase(double phi) {
  if (phi >= 0.0 && phi < kTwoPi) return phi;
  if (phi >= kTwoPi && phi < 2.0 * kTwoPi) return phi - kTwoPi;
  return wrap_phase_far(phi);
}

}  // namespace phasecast
