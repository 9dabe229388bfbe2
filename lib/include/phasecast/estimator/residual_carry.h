/// @file
/// The residual carry (beyond the paper): the model's error at the current phase persists
/// for a while, so the forecast at t + tau adds beta(tau) e_t. beta_k is the regression of
/// e_{t+k} on e_t pooled over channels at lag k frames, learned on-line from the stream's
/// own residuals, and beta(tau) is read at tau / (the stream's frame interval).
#pragma once

#include <Eigen/Core>

#include "phasecast/ring.h"

namespace phasecast {

struct CarryConfig {
  bool enabled = true;     ///< carry the latest residual into the forecast
  double horizon_s = 0.5;  ///< the carry's reach: lags up to this are learned (at up to kHistoryRateHz)
};

class ResidualCarry {
 public:
  static constexpr double kMemoryS = 2.0;  ///< time constant of the regression's statistics, s

  ResidualCarry(int channels, const CarryConfig& config, double model_rate_hz);

  /// Forget everything (the frame interval back to the model's).
  void reset();
  /// A new track: its residuals start afresh (the regression's statistics carry on).
  void restart() { ring_.clear(); }

  /// A frame came dt_s after the last: the stream's interval is the median of the last few
  /// (a drop is an outlier), and the lags learned span horizon_s at it.
  void note_interval(double dt_s);
  double frame_interval_s() const { return frame_dt_s_; }

  /// The slot for this frame's residual (D, degrees; 0 where unobserved), before commit().
  Eigen::Ref<Eigen::VectorXf> next_residual() { return residuals_.col(ring_.next()); }
  /// Take the residual just written, dt_s after the last, into the regression.
  void commit(double dt_s);
  /// The latest committed residual (D), or nullptr since the last reset or restart.
  const float* latest() const { return ring_.size() == 0 ? nullptr : residuals_.col(ring_.back(1)).data(); }
  /// beta at a lag in the stream's frames (tau / frame interval), linear between lags:
  /// 1 at lag 0 (the residual itself), 0 beyond the lags learned.
  float carry(double lag) const;

 private:
  CarryConfig cfg_;
  double model_rate_hz_;
  Eigen::MatrixXf residuals_;                 // D x (L + 1): the ring's residuals
  RingIndex ring_;
  Eigen::VectorXd norm2_;                     // L + 1: |e|^2 of each slot
  Eigen::VectorXd xy_, xx_, beta_;            // L each: the regression per lag
  int lags_ = 0;                              // lags learned now, <= L
  double frame_dt_s_ = 0.0;                   // the stream's frame interval
  Ring<double> recent_dt_s_;                  // the last intervals
  Eigen::Matrix<double, 9, 1> sorted_dt_s_;   // work space for their median
};

}  // namespace phasecast
