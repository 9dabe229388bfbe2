/// @file
/// The forecast's own noise per channel (beyond the paper): how far off what is forecast
/// has lately been, which the forecast's spread must state. The filter's R weighs frames
/// by the model-only innovations; once the cycle memory has a person's cycle the forecast
/// misses by far less than that (with R, the held-out people's 0.5 s band covered 91 % in
/// their first 0.4 s and 99 % after 2 s; with this, 95-97 % throughout).
#pragma once

#include <Eigen/Core>

#include "phasecast/estimator/cycle_memory.h"

namespace phasecast {

class ForecastNoise {
 public:
  /// time_constant_s: of the discounted mean of squared misses (0: unused, the forecast
  /// states the filter's R); floor_deg: the least sd;
  /// model_rate_hz: the rate the model's R was fitted at.
  ForecastNoise(int channels, double time_constant_s, double floor_deg, double model_rate_hz);

  /// Back to the model's R (D, deg^2), worth one frame at the model's rate: the first
  /// frames' own misses replace it at once (a person unlike anyone in training misses by
  /// far more).
  void restart(const Eigen::VectorXd& r_model_deg2);
  /// A frame (seen: its 0 / 1 mask, y0: its values with 0 where unobserved) dt_s after the
  /// last, against what the forecast would have said for it: the model's pose mu (D,
  /// degrees) pulled by the memory around the predicted phase, moved `hold` of the way to
  /// the held pose (D, NaN where unknown).
  void update(double dt_s, const double* seen, const double* y0, const double* mu, const CycleCell& cell,
              const float* held, float hold);
  /// The noise per channel, deg^2 (D).
  const Eigen::VectorXf& variance_deg2() const { return r_; }

 private:
  double time_constant_s_, floor_deg2_, model_rate_hz_;
  Eigen::VectorXf r_;     // D: the discounted mean of squared misses, deg^2
  Eigen::VectorXf n_;     // D: the weight behind it, 1 = a full time constant of frames
  Eigen::MatrixXf work_;  // D x 2: the held pose's mask and values
};

}  // namespace phasecast
