/// @file
/// Measurement (section 3.2, eq. 19): one frame against the model's pose at the predicted
/// state. The innovations r, the normalised residuals z, the robust weights and the
/// frame's precision for the filter and the M-step; and the adapted R they are normalised
/// by. The robust weights and the adapted R are beyond the paper (docs/algorithm.md,
/// section 4).
#pragma once

#include <Eigen/Core>

#include "phasecast/basis.h"

namespace phasecast {

struct MeasurementConfig {
  double robust_scale_sd = 3.0;   ///< Cauchy scale of the robust weights, standard deviations; 0: no weights
  double change_quantile = 0.75;  ///< quantile over the channels of |z| the change detector reads
  double r_adapt_s = 2.0;         ///< time constant of the adapted R, seconds; 0: R stays at its floor
};

/// What the gate and the change detector read of one frame.
struct FrameLevel {
  double median_abs_z = 0.0;  ///< median |z| over the observed channels (the gate's level)
  double change_abs_z = 0.0;  ///< the change quantile of |z| over them (the change detector's)
};

class Measurement {
 public:
  static constexpr double kMaxSquaredMissRatio = 100.0;  ///< a frame moves the adapted R by at most this times it

  /// r_floor_deg2: D, the floor of the adapted R (noise_floor_deg2), each > 0.
  Measurement(const MeasurementConfig& config, Eigen::VectorXd r_floor_deg2);

  /// The adapted R back to its floor (a new person).
  void reset() { r_deg2_ = r_floor_deg2_; }

  /// The frame y (D degrees, NaN unobserved, at least one observed) against the pose
  /// mu = M(phase) w + b of the table at style w and offsets b, with the phase's predicted
  /// variance p_phiphi (rad^2). info in (0, 1] scales the filter's precision (a frame
  /// counts for at most one in the filter; Estimator::frame_worth).
  FrameLevel linearise(const Eigen::Ref<const Eigen::VectorXd>& y, const BasisTable& table, double phase_rad,
                       double p_phiphi_rad2, const Eigen::VectorXd& style, const Eigen::VectorXd& offset_deg,
                       double info);
  /// R towards the frame's squared innovations (time constant r_adapt_s), floored, dt_s
  /// after the last frame; a channel not observed keeps its R.
  void adapt_noise(const Eigen::Ref<const Eigen::VectorXd>& y, double dt_s);

  // The last linearise()'s outputs, D each (0 where the channel was not observed).
  const Eigen::VectorXd& pose_deg() const { return mu_; }                  ///< mu = M(phase) w + b
  const Eigen::VectorXd& slope_deg_per_rad() const { return dmu_; }        ///< dmu / dphi
  const Eigen::VectorXd& residual_deg() const { return r_; }               ///< r = y - mu
  const Eigen::VectorXd& normalised() const { return z_; }                 ///< z = r / sqrt(R + dmu^2 P_phiphi)
  /// The frame's precision, robust weight / R, 1/deg^2: the M-step takes it times the
  /// frame's worth u, the filter times min(u, 1) (filter_precision()).
  const Eigen::VectorXd& precision() const { return rinv_; }
  const Eigen::VectorXd& filter_precision() const { return info_ < 1.0 ? filter_rinv_ : rinv_; }  ///< info x it
  const double* seen() const { return seen_.data(); }                      ///< 1 observed, 0 not
  const double* observed_deg() const { return y0_.data(); }                ///< y, 0 where not observed
  /// The adapted R, deg^2 (D).
  const Eigen::VectorXd& noise_deg2() const { return r_deg2_; }
  /// Its floor, deg^2 (D).
  const Eigen::VectorXd& floor_deg2() const { return r_floor_deg2_; }

 private:
  MeasurementConfig cfg_;
  Eigen::VectorXd r_floor_deg2_, r_deg2_;
  double info_ = 1.0;
  // Work space, sized once.
  Eigen::VectorXd mu_, dmu_, r_, z_, weight_, rinv_, filter_rinv_, seen_, y0_, sorted_;
};

}  // namespace phasecast
