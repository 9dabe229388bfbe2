/// @file
/// Forecast accuracy of the estimator and of the baselines on recorded clips
/// (the metrics of `phasecast eval`).
///
/// Metric: at frame t, the RMSE over the channels between the forecast made at t for
/// t + k and the true frame t + k. Scored frames run from `skip_s` after a segment
/// starts to the last frame whose whole horizon lies inside that segment. Errors are
/// reported on all channels and on the body channels (hands, fingers, thumbs left out).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "phasecast/estimator.h"
#include "phasecast/mocap.h"
#include "phasecast/model.h"
#include "phasecast/style_match.h"

namespace phasecast {

/// One recorded clip at the model's rate, in the model's channel order (T x D, degrees).
struct Segment {
  Segment() = default;
  Segment(std::string name_, Eigen::MatrixXd frames_, Eigen::MatrixXd feed_ = {})
      : name(std::move(name_)), frames(std::move(frames_)), feed(std::move(feed_)) {}

  std::string name;
  Eigen::MatrixXd frames;  ///< T x D at the model's rate, degrees: the truth (and what is fed, unless `feed`)
  Eigen::MatrixXd feed;    ///< optional: the same span at EvalOptions::stream_rate_hz, fed to the estimators
  /// Optional: the body root's world pose in every frame of `frames` (T x 12, body_root_poses
  /// of root_motion.h), and of `feed`. With it the estimator is fed the poses and the 3D
  /// forecast is scored (SegmentResult::body).
  Eigen::MatrixXd root_poses, feed_root_poses;
  /// Optional: the person's own skeleton, which the 3D forecast and its truth are placed on
  /// (null: the model's).
  std::shared_ptr<const Skeleton> skeleton;
};

struct EvalOptions {
  double horizon_s = 0.5;
  double skip_s = 0.2;              ///< not scored: the first seconds of each segment
  /// Frames per second the segments' `feed` is played at (0: `frames` at the model's rate).
  /// Forecasts stay at the model's step; those made on a fed frame that falls on the
  /// model's grid are scored against `frames` (every other one at 120 Hz, all at 30).
  double stream_rate_hz = 0.0;
  std::vector<int> report_steps = {6, 12, 24, 30};
  bool keep_series = true;          ///< keep per-frame errors and forecasts for plots
  /// Channels whose horizon forecast and truth are kept per frame (the paper's Fig. 3);
  /// names absent from the model are skipped.
  std::vector<std::string> trace_channels = {"rfemur.rx", "rtibia.rx", "lhumerus.rz"};
  /// Also score three hindsight bounds (SegmentResult::bounds; on-line protocol at the
  /// model's rate only). They are not predictors: each reads its segment's own mean cycle,
  /// made from all of its frames (the scored ones included) or from its other cycles.
  bool hindsight_bounds = false;
  int bound_bins = 32;  ///< phase bins of that mean cycle
  /// On-line protocol: SegmentResult::style, the nearest training style this long into
  /// each segment (or at its last frame, when shorter), from what the stream has learned
  /// by then (style_match.h). 0: not matched.
  double style_at_s = 2.0;
  /// Instants, seconds into each segment, whose 3D forecast is kept for a stick figure
  /// (SegmentResult::ghosts; with keep_series). One past the segment's last scored frame
  /// is skipped.
  std::vector<double> ghost_at_s = {2.0};
};

/// One channel's forecast at the horizon against the truth, per scored frame.
struct ChannelTrace {
  std::string channel;
  std::vector<double> t_s;        ///< time the forecast is for (frame time + horizon), seconds
  std::vector<double> predicted;  ///< degrees
  std::vector<double> observed;   ///< degrees
};

/// Squared-error sums by horizon step, turned into RMSE on demand.
struct ErrorTable {
  Eigen::VectorXd sse_all, sse_body;  ///< per step k = 1..N
  Eigen::VectorXd count;              ///< forecasts scored at each step
  double frames = 0;                  ///< forecasts scored
  int channels_all = 0, channels_body = 0;
  void resize(int steps, int all, int body);
  void add(const ErrorTable& o);      ///< pool; a shorter table adds to the first steps
  int steps() const { return static_cast<int>(sse_all.size()); }
  double rmse_all(int step) const;    ///< step in 1..N
  double rmse_body(int step) const;
  double mean_rmse_all() const;       ///< RMSE pooled over every scored step
  double mean_rmse_body() const;
};

/// Mean per-joint position error by horizon step: the mean over the joints of the
/// distance between forecast and true positions, by forward kinematics of the model's
/// skeleton, root-relative (the root channels, which the model does not forecast, at
/// their rest values in both). The joints are those the model's channels move.
struct PositionTable {
  Eigen::VectorXd sum_m;  ///< per step k = 1..N: summed over forecasts, metres
  Eigen::VectorXd count;
  void resize(int steps);
  void add(const PositionTable& o);
  int steps() const { return static_cast<int>(sum_m.size()); }
  double mpjpe_mm(int step) const;  ///< step in 1..N; NaN if nothing was scored
};

/// 3D accuracy by horizon step, summed over forecasts (body_forecast.h's joints, in the
/// capture's world frame): global MPJPE over the P joints, the body root included;
/// root-relative MPJPE over the P - 1 below it, each pose's body root translation taken
/// out; the body root's position error, and its heading error.
struct BodyTable {
  Eigen::VectorXd global_m, relative_m, root_m, heading_rad;  ///< per step k = 1..N, sums
  Eigen::VectorXd count;
  double covered = 0, counted = 0;  ///< joint coordinates inside mean +- 2 std (a forecast that states a std)
  void resize(int steps);
  void add(const BodyTable& o);
  int steps() const { return static_cast<int>(count.size()); }
  /// Step in 1..N, or 0: over every step. NaN if nothing was scored.
  double global_mm(int step) const;
  double relative_mm(int step) const;
  double root_mm(int step) const;
  double heading_deg(int step) const;
  double coverage() const { return counted > 0 ? covered / counted : std::numeric_limits<double>::quiet_NaN(); }
};

/// The body root's path per scored frame: where it was at t_s, and where the forecast made
/// one horizon before said it would be (world frame, metres).
struct RootTrace {
  std::vector<double> t_s;
  std::vector<Eigen::Vector3d> true_m, predicted_m;
};

/// The 3D forecast made at one instant (EvalOptions::ghost_at_s), for a stick figure: the
/// pose then, and the truth and the forecast at steps 0.1 s apart up to the horizon, with
/// the forecast's std at the horizon. Joint p's x, y, z are rows 3p .. 3p + 2 (metres).
struct BodyGhost {
  double t_s = 0.0;                     ///< seconds into the segment
  Eigen::VectorXd now_m;                ///< 3P
  std::vector<double> ahead_s;          ///< seconds ahead of each step kept, the horizon last
  Eigen::MatrixXd truth_m, forecast_m;  ///< 3P x steps kept
  Eigen::VectorXd sd_m;                 ///< 3P, at the horizon
};

/// SegmentResult::body's keys: the model, then the baselines on the same frames.
///   zero_velocity           every joint held where it is
///   constant_velocity       every joint and the heading at their rate over the last 0.1 s
///   constant_root_velocity  the root at its mean velocity over the last 1 s (or as much
///                           as there is), the pose held rigid, the heading held
///   floor_root_velocity     the same, its velocity on the floor only: the height held.
///                           A partial second's mean takes part of a bob, and a runner's
///                           bob carried on for 0.5 s misses by more than holding it.
inline constexpr const char* kBodyPredictors[] = {"model", "zero_velocity", "constant_velocity",
                                                  "constant_root_velocity", "floor_root_velocity"};

struct SegmentResult {
  std::string name;
  int frames = 0, scored = 0;
  ErrorTable model;
  std::map<std::string, ErrorTable> baselines;  ///< zero_velocity, constant_velocity, average_model
  /// With EvalOptions::hindsight_bounds: the segment's own mean cycle per channel, at the
  /// phases the filter had, read at the phase the filter reached at t + k
  /// (own_cycle_reached_phase) and at the phase it forecast at t, phi_t + omega_t k dt
  /// (own_cycle_forecast_phase): what a forecaster that already knew this person's cycle
  /// would reach with the filter's phase, and with its forecast of the phase. And
  /// own_other_cycles_reached_phase: each true frame from the mean of the segment's
  /// frames more than half a cycle from it (the filter's phase unwrapped), at the phase
  /// reached; the first bound reads a trial of two or three cycles back to itself, this
  /// one says how well the person's other cycles, before and after, foretell this one.
  std::map<std::string, ErrorTable> bounds;
  /// With a model that has a skeleton (on-line protocol): MPJPE of the model and of
  /// zero velocity, keys "model" and "zero_velocity". Empty otherwise.
  std::map<std::string, PositionTable> mpjpe;
  int mpjpe_joints = 0;  ///< joints the MPJPE averages over
  /// With root poses (Segment::root_poses) and a model that gives positions (on-line
  /// protocol): the 3D forecast against the truth, keyed by kBodyPredictors.
  std::map<std::string, BodyTable> body;
  std::vector<std::string> body_joints;  ///< the P joints, body root first
  /// The joints the MPJPE and the coverage count, each point once (BodyForecaster::distinct_joints).
  std::vector<std::string> body_scored;
  std::vector<int> body_parents;         ///< each joint's parent among them (-1: the body root)
  int body_up_axis = 1;                  ///< the world's up axis (0 x, 1 y, 2 z)
  RootTrace root_trace;                  ///< with keep_series and `body`
  std::vector<BodyGhost> ghosts;         ///< with keep_series and `body`: at EvalOptions::ghost_at_s
  /// With EvalOptions::style_at_s and a model whose trials have postures: the nearest
  /// training style, matched style_at_s seconds into the segment (after style_at_s_used).
  std::optional<StyleMatch> style;
  double style_at_s_used = 0.0;
  double convergence_s = 0.0;  ///< NaN if the error never settles
  double coverage_2std = 0.0;  ///< fraction of true values inside mean +- 2 std
  double covered = 0, counted = 0;
  /// On-line protocol: per channel, the model's squared error at the horizon summed over
  /// the scored frames (D, degrees^2; RMSE = sqrt(channel_sse / scored)). Empty offline.
  Eigen::VectorXd channel_sse;
  // Per scored frame (keep_series): time (s), 0.5 s model and baseline RMSE (all channels).
  std::vector<double> t_s, horizon_rmse, horizon_rmse_zero, horizon_rmse_average;
  // ... and at the horizon the model's own stated error, sqrt(mean_d std_d^2) (degrees),
  // and the share of channels inside mean +- 2 std: whether the stated spread is honest
  // frame by frame (in a stream's first second as well as later).
  std::vector<double> horizon_sd_rms, horizon_coverage;
  std::vector<ChannelTrace> traces;
};

struct EvalResult {
  double rate_hz = 0.0, horizon_s = 0.0;
  int steps = 0;
  std::string protocol;
  std::vector<SegmentResult> segments;
  SegmentResult overall;  ///< pooled over every scored frame
};

/// Why `frames` (T x D at the model's rate) are too short to score a forecast of
/// `horizon_s` after one whole cycle, or "" when they are long enough. The cycle is the
/// take's own period (estimate_period, eq. 3), or the model's slowest when the take is
/// too short to show one.
std::string too_short_to_score(const Model& model, const Eigen::MatrixXd& frames, double horizon_s);

/// A recorded clip as a segment of `model`: its channels in the model's layout and at its
/// rate, as the model's angles (reference_angles.h, as the daemon takes a source's file
/// angles), at `stream_rate_hz` too when it is > 0. With the clip's body root poses and
/// skeleton when the model gives positions and the clip's skeleton carries the model's
/// channels; `why_no_3d` (when given) then says why not, or is "".
Segment segment_of(const MotionClip& clip, const Model& model, double stream_rate_hz = 0.0,
                   std::string* why_no_3d = nullptr);

/// Body channels: every channel except hands, fingers and thumbs (46 of the CMU 56).
std::vector<bool> body_channel_mask(const std::vector<std::string>& channels);

/// The paper's on-line protocol: the segments are played back to back as one stream
/// (no reset at the switches), a forecast every frame; baselines in the same pass.
EvalResult evaluate_online(const std::shared_ptr<const Model>& model, const std::vector<Segment>& segments,
                           const EstimatorConfig& config, const EvalOptions& options = {});

/// The paper's offline protocol: each segment is adapted on its first `adapt_s` seconds
/// by offline EM (EKF + RTS smoother), then predicted open loop to its end; step k is
/// k frames after the adaptation window. Baselines from the last adapted frame(s), and
/// the average model (style fixed at the training mean, no offsets).
EvalResult evaluate_offline(const std::shared_ptr<const Model>& model, const std::vector<Segment>& segments,
                            const EstimatorConfig& config, double adapt_s);

}  // namespace phasecast
