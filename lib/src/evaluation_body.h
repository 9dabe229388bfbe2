// The 3D scoring of `phasecast eval` (evaluation.h, BodyTable): the body forecast and the
// baselines against the recorded joints, placed by the same forward kinematics.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "phasecast/body_forecast.h"
#include "phasecast/estimator.h"
#include "phasecast/evaluation.h"

namespace phasecast {

class BodyScorer {
 public:
  /// Forecasts of `steps` steps of the model's frame; inactive when the model gives no
  /// positions (BodyForecaster::unavailable_because).
  BodyScorer(const Model& model, int steps);
  bool active() const { return available_; }

  /// A segment's truth: its frames (T x D, the model's angles) at its root poses (T x 12)
  /// on its skeleton (Segment::skeleton), and the tables of seg sized.
  void begin(const Segment& segment, SegmentResult& seg);
  /// Score the forecasts made at the segment's frame t (0 its first): the estimator's
  /// (its angles `fc` and its root) and the baselines'.
  void score(SegmentResult& seg, Eigen::Index t, const Forecast& fc, const Estimator& est);

 private:
  /// Add a guess for truth frame t + k (3P positions, the heading) at step k to `table`;
  /// sd_m (3P) or null: the guess states no std.
  void add(BodyTable& table, Eigen::Index t, int k, const Eigen::Ref<const Eigen::VectorXd>& guess_m,
           double heading_rad, const float* sd_m) const;
  void score_baselines(SegmentResult& seg, Eigen::Index t);

  const Model& model_;
  bool available_;
  std::optional<BodyForecaster> body_;  // the segment's
  int steps_ = 0, joints_ = 0, up_ = 1;  // N, P and the up axis
  double dt_s_ = 0.0;
  Eigen::Index window_cv_ = 0, window_root_ = 0;  // frames: 0.1 s and 1 s at the model's rate
  Eigen::MatrixXd truth_m_;      // 3P x T: every frame's joints
  Eigen::VectorXd heading_rad_;  // T: the body root's heading, unwrapped along the segment
  RootForecast root_;
  BodyForecast fc_;
  Eigen::VectorXd guess_;        // 3P
};

}  // namespace phasecast
