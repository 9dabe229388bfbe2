/// @file
/// Offline approximate EM for a whole clip (paper section 3.1, docs/algorithm.md, section 6): E-step
/// by the EKF plus the Rauch-Tung-Striebel smoother (beyond the paper), M-step by batch
/// least squares for the style (and the offsets in the product preset), iterated until
/// the likelihood of the innovations stops improving.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "phasecast/estimator.h"

namespace phasecast {

struct OfflineFit {
  Eigen::VectorXd style;      ///< J
  Eigen::VectorXd offset;     ///< D, degrees (zero in the paper preset)
  double omega = 0.0;         ///< at the last frame, rad/s
  double phase = 0.0;         ///< at the last frame, rad in [0, 2 pi)
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Identity();  ///< of [omega, phi] at the last frame
  Eigen::VectorXd r_deg2;     ///< D, observation variance used (training R or the residuals')
  int iterations = 0;
  std::vector<double> log_likelihood;  ///< per iteration, of the innovations (nats)
  std::vector<double> smoothed_phase;  ///< per frame, unwrapped, rad
};

/// Fit a clip of T x D frames at `rate_hz` (degrees, NaN = unobserved). Uses the
/// config's robust weighting, offsets, Q scale and style prior target.
OfflineFit fit_offline(const std::shared_ptr<const Model>& model, const BasisTable& table,
                       const Eigen::MatrixXd& frames, double rate_hz, const EstimatorConfig& config,
                       int max_iterations = 20, double tolerance = 1e-5);

/// Open-loop forecast of `steps` frames of `dt_s` from the fit's last frame.
void forecast_offline(const OfflineFit& fit, const Model& model, const BasisTable& table,
                      const EstimatorConfig& config, int steps, double dt_s, Forecast& out);

}  // namespace phasecast
