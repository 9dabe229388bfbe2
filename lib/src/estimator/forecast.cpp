// The estimator's forecast: its state handed to the Forecaster.
#include "phasecast/error.h"
#include "phasecast/estimator.h"

namespace phasecast {

void Estimator::forecast(int steps, double dt_s, Forecast& out) const {
  if (!initialised_) throw Error("Estimator::forecast: no frame yet");
  if (steps < 1 || !(dt_s > 0.0)) throw Error("Estimator::forecast: need steps >= 1 and dt > 0");
  ForecastState s;
  s.phase_rad = ekf_.phase();
  s.omega_rad_s = ekf_.omega();
  s.covariance = ekf_.covariance();
  s.style = &em_.style();
  s.offset_deg = &em_.offset();
  s.filter_r_deg2 = &measurement_.noise_deg2();
  s.own_noise_deg2 = cfg_.forecast_r_s > 0.0 ? forecast_noise_.variance_deg2().data() : nullptr;
  // The current pose: the latest frame that observed anything (the history holds one once initialised).
  s.current_pose_deg = history_.frame(1).data();
  s.residual_deg = cfg_.carry.enabled ? carry_.latest() : nullptr;
  s.carry = &carry_;
  s.memory = &memory_;
  s.held_deg = cfg_.hold.enabled ? hold_.latest_frame() : nullptr;  // the latest frame (arbitrate() kept it)
  s.hold_weight = hold_.weight();
  forecaster_.forecast(s, steps, dt_s, out);
}

}  // namespace phasecast
