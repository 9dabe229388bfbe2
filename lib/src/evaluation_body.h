// The positions `phasecast eval` scores (evaluation.h): the root-relative MPJPE of the
// angles alone (PositionTable), and the 3D forecast and its baselines against the recorded
// joints, placed by the same forward kinematics (BodyTable).
#pragma once

#include <Eigen/Core>
#include <optional>

#include "phasecast/body_forecast.h"
#include "phasecast/estimator.h"
#include "phasecast/evaluation.h"

namespace phasecast {

/// Forward kinematics of a model's channel values on its skeleton, for MPJPE: the other
/// channels at their rest values, and the joints the model's channels move, each point
/// once (repeats_a_point).
class PoseScorer {
 public:
  explicit PoseScorer(const Model& model) : skeleton_(model.skeleton) {
    if (!skeleton_) return;
    const Skeleton& s = *skeleton_;
    values_ = s.rest_values;
    std::vector<char> moved_by(s.joints.size(), 0);
    for (const auto& name : model.channels) {
      const int c = s.find_channel(name);
      column_.push_back(c);
      moved_by[static_cast<size_t>(s.channels[static_cast<size_t>(c)].joint)] = 1;
    }
    for (int j = 0; j < s.joint_count(); ++j) {  // moved: below a joint with a model channel
      if (repeats_a_point(s, j)) continue;          // each point once
      for (int p = s.joints[static_cast<size_t>(j)].parent; p >= 0; p = s.joints[static_cast<size_t>(p)].parent)
        if (moved_by[static_cast<size_t>(p)]) {
          joints_.push_back(j);
          break;
        }
    }
    truth_.resize(s);
    guess_.resize(s);
  }
  bool active() const { return skeleton_ && !joints_.empty(); }
  int joints() const { return static_cast<int>(joints_.size()); }

  /// Mean distance (m) over the joints between the poses of two frames of model channels.
  double mean_distance_m(const Eigen::VectorXd& truth, const Eigen::VectorXd& guess) {
    pose_of(truth, truth_);
    pose_of(guess, guess_);
    double sum = 0;
    for (int j : joints_) sum += (truth_.positions_m.col(j) - guess_.positions_m.col(j)).norm();
    return sum / static_cast<double>(joints_.size());
  }

 private:
  void pose_of(const Eigen::VectorXd& q, SkeletonPose& pose) {
    for (size_t d = 0; d < column_.size(); ++d) values_(column_[d]) = q(static_cast<Eigen::Index>(d));
    forward_kinematics(*skeleton_, values_, pose);
  }

  std::shared_ptr<const Skeleton> skeleton_;
  Eigen::VectorXd values_;
  std::vector<int> column_;  // skeleton channel of each model channel
  std::vector<int> joints_;
  SkeletonPose truth_, guess_;
};

class BodyScorer {
 public:
  /// Forecasts of `steps` steps of the model's frame; inactive when the model gives no
  /// positions (BodyForecaster::unavailable_because). The root trace and the ghosts as
  /// `options` asks (keep_series, ghost_at_s).
  BodyScorer(const Model& model, int steps, const EvalOptions& options);
  bool active() const { return available_; }

  /// A segment's truth: its frames (T x D, the model's angles) at its root poses (T x 12)
  /// on its skeleton (Segment::skeleton), and the tables of seg sized.
  void begin(const Segment& segment, SegmentResult& seg);
  /// Score the forecasts made at the segment's frame t (0 its first), `time_s` into the
  /// stream: the estimator's (its angles `fc` and its root) and the baselines'.
  void score(SegmentResult& seg, Eigen::Index t, double time_s, const Forecast& fc, const Estimator& est);

 private:
  /// Add a guess for truth frame t + k (3P positions, the heading) at step k to `table`;
  /// sd_m (3P) or null: the guess states no std.
  void add(BodyTable& table, Eigen::Index t, int k, const Eigen::Ref<const Eigen::VectorXd>& guess_m,
           double heading_rad, const float* sd_m) const;
  void score_baselines(SegmentResult& seg, Eigen::Index t);
  /// The root trace's row for frame t's forecast, and a ghost if t is one of ghost_frames_.
  void keep_series(SegmentResult& seg, Eigen::Index t, double time_s) const;

  const Model& model_;
  bool available_;
  bool keep_series_;
  std::vector<double> ghost_at_s_;
  std::vector<Eigen::Index> ghost_frames_;  // the segment's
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
