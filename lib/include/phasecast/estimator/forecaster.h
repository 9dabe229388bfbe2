/// @file
/// The forecast (paper section 3.3): the phase state propagated to each of N steps, the
/// bases' mean there with the offset, the cycle memory's pull, the carried residual, the
/// first cycle's shrinkage and the hold fallback, and a per-channel standard deviation
/// (eq. 12) from the noise, the GP variance and the phase's spread.
#pragma once

#include <Eigen/Core>
#include <memory>

#include "phasecast/basis.h"
#include "phasecast/estimator/cycle_memory.h"
#include "phasecast/estimator/residual_carry.h"
#include "phasecast/filter.h"

namespace phasecast {

/// N-step forecast; column k - 1 is step k (1..N) at t + k dt, so the column-major
/// storage is step-major as on the wire. Single precision, as sent.
struct Forecast {
  double dt_s = 0.0;
  Eigen::MatrixXf mean;  ///< D x N, degrees
  Eigen::MatrixXf std;   ///< D x N, degrees
};

/// What a forecast reads of the estimator's state at its time.
struct ForecastState {
  double phase_rad = 0.0, omega_rad_s = 0.0;
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Identity();  ///< of [omega, phi]
  const Eigen::VectorXd* style = nullptr;                    ///< J
  const Eigen::VectorXd* offset_deg = nullptr;               ///< D
  const Eigen::VectorXd* filter_r_deg2 = nullptr;            ///< D: the filter's (adapted) R
  const float* own_noise_deg2 = nullptr;  ///< D: the forecast's own noise (ForecastNoise), or null: the filter's R
  const double* current_pose_deg = nullptr;  ///< D: the latest frame (NaN unobserved)
  const float* residual_deg = nullptr;       ///< D: the residual to carry, or null
  const ResidualCarry* carry = nullptr;      ///< its regression and the stream's frame interval
  const CycleMemory* memory = nullptr;       ///< the person's own cycle
  const float* held_deg = nullptr;           ///< D: the held pose (NaN unobserved), or null: no hold
  float hold_weight = 0.0f;                  ///< the held pose's share, [0, 1]
};

class Forecaster {
 public:
  /// q: the process noise the forecast's phase spread grows by; unseen_shrink: the first
  /// cycle's shrinkage (EstimatorConfig::unseen_shrink).
  Forecaster(std::shared_ptr<const BasisTable> table, ProcessNoise q, double unseen_shrink);

  /// `steps` steps of `dt_s` seconds from `state` into `out` (resized; no allocation when
  /// called again with the same size). Preconditions: steps >= 1, dt_s > 0.
  void forecast(const ForecastState& state, int steps, double dt_s, Forecast& out);

 private:
  /// One forecast step over the D channels (the hot loop; see forecaster.cpp).
  static void step(int D, const float* b, const CycleCell& cell, float beta, const float* res, const float* r,
                   float r_keep, const float* r_young, float latent, const float* dmu, float p_phi, const float* now,
                   const float* shrink, float* mu, float* sd);

  std::shared_ptr<const BasisTable> table_;
  ProcessNoise q_;
  float unseen_shrink_;
  // Work space (single precision, as the forecast).
  Eigen::VectorXf b_f_, r_eff_f_, resid_f_, now_f_, shrink_f_;  // D
  Eigen::MatrixXf dmu_steps_;                                    // D x steps: d mu / d phi per step
  Eigen::VectorXd latent_steps_;                                 // steps: the latent GP variance per step
};

}  // namespace phasecast
