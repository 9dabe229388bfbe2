/// @file
/// The hold fallback (beyond the paper): a person who stops is forecast to stay still,
/// not to walk on. Each frame, the model's prediction for t + h and the frame itself
/// (what holding the pose predicts) are kept; when t + h arrives both are scored, and the
/// forecast moves towards the held pose by the share the scores give it.
#pragma once

#include <Eigen/Core>

#include "phasecast/ring.h"

namespace phasecast {

struct HoldConfig {
  bool enabled = true;    ///< move forecasts towards the current pose when holding it has lately predicted better
  double memory_s = 0.3;  ///< time constant of the two predictions' scores, s
};

class HoldFallback {
 public:
  static constexpr double kScoreS = 0.2;     ///< the horizon h both predictions are scored at, s
  static constexpr double kStillDeg = 3.0;   ///< a pose that moves less than this (RMS over h) is held still
  static constexpr int kPredictions = 32;    ///< predictions kept: h at up to 150 frames per second

  HoldFallback(int channels, const HoldConfig& config);

  void reset();

  /// Score the two predictions made for this frame (t_s, dt_s after the last; y D
  /// degrees, NaN unobserved) and update the held pose's share.
  void score(double t_s, double dt_s, const Eigen::Ref<const Eigen::VectorXd>& y);
  /// The column to write the model's prediction for t_s + kScoreS into (D, degrees),
  /// before remember() keeps it with the frame.
  float* prediction() { return model_.col(ring_.next()).data(); }
  /// Keep the prediction just written and the frame y (the held pose) for t_s + kScoreS.
  void remember(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y);

  /// The share of the held pose in the forecast, [0, 1].
  float weight() const { return weight_; }
  /// When the held pose last had the larger share (s; -inf: never).
  double still_since_s() const { return still_t_s_; }
  /// The latest frame remembered (D, degrees, NaN unobserved; all NaN before the first).
  const float* latest_frame() const { return frame_.col(ring_.back(1)).data(); }

 private:
  HoldConfig cfg_;
  Eigen::MatrixXf model_, frame_;  // D x kPredictions: the model's prediction and the frame, per slot
  Eigen::VectorXd target_s_;       // kPredictions: the time each slot predicts
  RingIndex ring_;
  double score_model_ = 0.0, score_hold_ = 0.0;  // discounted mean squared errors, deg^2
  int scores_ = 0;
  float weight_ = 0.0f;
  double still_t_s_ = 0.0;
};

}  // namespace phasecast
