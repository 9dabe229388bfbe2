#include "evaluation_body.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "phasecast/error.h"
#include "phasecast/reference_angles.h"
#include "phasecast/root_motion.h"
#include "phasecast/signal.h"

namespace phasecast {

void PositionTable::resize(int steps) {
  sum_m = Eigen::VectorXd::Zero(steps);
  count = Eigen::VectorXd::Zero(steps);
}

void PositionTable::add(const PositionTable& o) {
  if (o.steps() > steps()) {
    PositionTable grown;
    grown.resize(o.steps());
    grown.sum_m.head(steps()) = sum_m;
    grown.count.head(steps()) = count;
    *this = grown;
  }
  sum_m.head(o.steps()) += o.sum_m;
  count.head(o.steps()) += o.count;
}

double PositionTable::mpjpe_mm(int step) const {
  return count(step - 1) > 0 ? 1000.0 * sum_m(step - 1) / count(step - 1) : std::numeric_limits<double>::quiet_NaN();
}

void BodyTable::resize(int steps) {
  for (Eigen::VectorXd* v : {&global_m, &relative_m, &root_m, &heading_rad, &count}) v->setZero(steps);
  covered = counted = 0;
}

void BodyTable::add(const BodyTable& o) {
  if (o.steps() > steps()) {
    BodyTable grown;
    grown.resize(o.steps());
    for (auto [to, from] : {std::pair{&grown.global_m, &global_m}, {&grown.relative_m, &relative_m},
                            {&grown.root_m, &root_m}, {&grown.heading_rad, &heading_rad}, {&grown.count, &count}})
      to->head(steps()) = *from;
    grown.covered = covered;
    grown.counted = counted;
    *this = grown;
  }
  global_m.head(o.steps()) += o.global_m;
  relative_m.head(o.steps()) += o.relative_m;
  root_m.head(o.steps()) += o.root_m;
  heading_rad.head(o.steps()) += o.heading_rad;
  count.head(o.steps()) += o.count;
  covered += o.covered;
  counted += o.counted;
}

namespace {

constexpr double kGhostEveryS = 0.1;  // a ghost's steps: 0.1 s apart

/// Sum over step `step` (1..N), or over every step (0), divided by its count.
double mean_of(const Eigen::VectorXd& sum, const Eigen::VectorXd& count, int step) {
  const double n = step == 0 ? count.sum() : count(step - 1);
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  return (step == 0 ? sum.sum() : sum(step - 1)) / n;
}

}  // namespace

double BodyTable::global_mm(int step) const { return 1e3 * mean_of(global_m, count, step); }
double BodyTable::relative_mm(int step) const { return 1e3 * mean_of(relative_m, count, step); }
double BodyTable::root_mm(int step) const { return 1e3 * mean_of(root_m, count, step); }
double BodyTable::heading_deg(int step) const { return mean_of(heading_rad, count, step) * 180.0 / std::numbers::pi; }

Segment segment_of(const MotionClip& clip, const Model& model, double stream_rate_hz, std::string* why_no_3d) {
  Eigen::MatrixXd joints = joints_in_layout(clip, model.channels);
  reference_angles_of(model).from_file_rows(joints);
  Segment segment(clip.name, resample(joints, clip.rate_hz, model.rate_hz),
                  stream_rate_hz > 0.0 ? resample(joints, clip.rate_hz, stream_rate_hz) : Eigen::MatrixXd());
  std::string why = BodyForecaster::unavailable_because(model);
  if (why.empty() && !clip.skeleton) why = "the clip has no skeleton";
  if (why.empty()) try {
      BodyForecaster fits(model, clip.skeleton);  // the clip's skeleton carries the model's channels
    } catch (const Error& e) {
      why = e.what();
    }
  if (why_no_3d) *why_no_3d = why;
  if (!why.empty()) return segment;
  const Eigen::MatrixXd poses = body_root_poses(*clip.skeleton, skeleton_frames(clip));
  segment.skeleton = clip.skeleton;
  segment.root_poses = resample(poses, clip.rate_hz, model.rate_hz);
  if (stream_rate_hz > 0.0) segment.feed_root_poses = resample(poses, clip.rate_hz, stream_rate_hz);
  return segment;
}

BodyScorer::BodyScorer(const Model& model, int steps, const EvalOptions& options)
    : model_(model),
      available_(BodyForecaster::unavailable_because(model).empty()),
      keep_series_(options.keep_series),
      ghost_at_s_(options.ghost_at_s),
      steps_(steps),
      up_(model.root_motion ? static_cast<int>(model.root_motion->frame.up) : 1),
      dt_s_(1.0 / model.rate_hz),
      window_cv_(std::max<Eigen::Index>(1, std::lround(0.1 * model.rate_hz))),
      window_root_(std::max<Eigen::Index>(1, std::lround(1.0 * model.rate_hz))) {}

void BodyScorer::begin(const Segment& segment, SegmentResult& seg) {
  const Eigen::MatrixXd &frames = segment.frames, &root_poses = segment.root_poses;
  body_.emplace(model_, segment.skeleton);
  joints_ = body_->joints();
  guess_.resize(3 * joints_);
  if (root_poses.rows() != frames.rows() || root_poses.cols() != 12)
    throw Error("eval: segment " + seg.name + " has " + std::to_string(root_poses.rows()) + " x " +
                std::to_string(root_poses.cols()) + " root poses for " + std::to_string(frames.rows()) +
                " frames (T x 12 are needed)");
  const auto T = frames.rows();
  truth_m_.resize(3 * joints_, T);
  heading_rad_.resize(T);
  Eigen::Matrix3Xd placed;
  for (Eigen::Index t = 0; t < T; ++t) {
    const RootPose pose = root_pose_row(root_poses, t);
    body_->place(frames.row(t).transpose(), pose, placed);
    truth_m_.col(t) = Eigen::Map<const Eigen::VectorXd>(placed.data(), 3 * joints_);
    const double h = root_heading_rad(body_->root_frame(), pose.orientation);
    heading_rad_(t) = t == 0 ? h : heading_rad_(t - 1) + std::remainder(h - heading_rad_(t - 1), 2.0 * std::numbers::pi);
  }
  for (const char* name : kBodyPredictors) seg.body[name].resize(steps_);
  seg.body_joints = body_->joint_names();
  seg.body_scored.clear();
  for (const int p : body_->distinct_joints()) seg.body_scored.push_back(body_->joint_names()[static_cast<size_t>(p)]);
  seg.body_up_axis = up_;
  seg.body_parents = body_->joint_parents();
  ghost_frames_.clear();
  for (const double at_s : ghost_at_s_) ghost_frames_.push_back(std::lround(at_s / dt_s_));
}

void BodyScorer::add(BodyTable& table, Eigen::Index t, int k, const Eigen::Ref<const Eigen::VectorXd>& guess_m,
                     double heading_rad, const float* sd_m) const {
  const auto truth = truth_m_.col(t + k);
  double global = 0.0, relative = 0.0;
  const Eigen::Vector3d root_miss = guess_m.head<3>() - truth.head<3>();
  const std::vector<int>& points = body_->distinct_joints();  // the body root first
  for (const int p : points) {
    const Eigen::Vector3d miss = guess_m.segment<3>(3 * p) - truth.segment<3>(3 * p);
    global += miss.norm();
    if (p > 0) relative += (miss - root_miss).norm();
    if (sd_m == nullptr) continue;
    for (int a = 0; a < 3; ++a) table.covered += std::abs(miss(a)) <= 2.0 * sd_m[3 * p + a] ? 1 : 0;
    table.counted += 3;
  }
  const auto n = static_cast<double>(points.size());
  table.global_m(k - 1) += global / n;
  table.relative_m(k - 1) += n > 1 ? relative / (n - 1) : 0.0;
  table.root_m(k - 1) += root_miss.norm();
  table.heading_rad(k - 1) += std::abs(std::remainder(heading_rad - heading_rad_(t + k), 2.0 * std::numbers::pi));
  table.count(k - 1) += 1;
}

void BodyScorer::score(SegmentResult& seg, Eigen::Index t, double time_s, const Forecast& fc, const Estimator& est) {
  est.forecast_root(steps_, dt_s_, root_);
  body_->forecast(fc, root_, fc_);
  BodyTable& model = seg.body["model"];
  for (int k = 1; k <= steps_; ++k) {
    guess_ = fc_.position_m.col(k - 1).cast<double>();
    add(model, t, k, guess_, root_.heading_rad(k - 1), fc_.position_sd_m.col(k - 1).data());
  }
  score_baselines(seg, t);
  if (keep_series_) keep_series(seg, t, time_s);
}

void BodyScorer::keep_series(SegmentResult& seg, Eigen::Index t, double time_s) const {
  RootTrace& trace = seg.root_trace;
  trace.t_s.push_back(time_s + steps_ * dt_s_);
  trace.true_m.push_back(truth_m_.col(t + steps_).head<3>());
  trace.predicted_m.push_back(fc_.position_m.col(steps_ - 1).head<3>().cast<double>());
  if (std::find(ghost_frames_.begin(), ghost_frames_.end(), t) == ghost_frames_.end()) return;
  BodyGhost& ghost = seg.ghosts.emplace_back();
  ghost.t_s = static_cast<double>(t) * dt_s_;
  ghost.now_m = truth_m_.col(t);
  const int every = std::max(1, static_cast<int>(std::lround(kGhostEveryS / dt_s_)));
  std::vector<int> kept;
  for (int k = every; k < steps_; k += every) kept.push_back(k);
  kept.push_back(steps_);
  ghost.truth_m.resize(3 * joints_, static_cast<Eigen::Index>(kept.size()));
  ghost.forecast_m.resizeLike(ghost.truth_m);
  for (size_t i = 0; i < kept.size(); ++i) {
    ghost.ahead_s.push_back(kept[i] * dt_s_);
    ghost.truth_m.col(static_cast<Eigen::Index>(i)) = truth_m_.col(t + kept[i]);
    ghost.forecast_m.col(static_cast<Eigen::Index>(i)) = fc_.position_m.col(kept[i] - 1).cast<double>();
  }
  ghost.sd_m = fc_.position_sd_m.col(steps_ - 1).cast<double>();
}

void BodyScorer::score_baselines(SegmentResult& seg, Eigen::Index t) {
  const auto now = truth_m_.col(t);
  // Constant velocity: every coordinate and the heading at their rate over the last 0.1 s.
  const Eigen::Index w = std::min(window_cv_, t), W = std::min(window_root_, t);
  const Eigen::VectorXd rate = w > 0 ? Eigen::VectorXd((now - truth_m_.col(t - w)) / static_cast<double>(w))
                                     : Eigen::VectorXd::Zero(3 * joints_);
  const double turn = w > 0 ? (heading_rad_(t) - heading_rad_(t - w)) / static_cast<double>(w) : 0.0;
  // Constant root velocity: the body root's mean velocity over the last second, and the
  // same on the floor alone.
  const Eigen::Vector3d drift =
      W > 0 ? Eigen::Vector3d((now.head<3>() - truth_m_.col(t - W).head<3>()) / static_cast<double>(W))
            : Eigen::Vector3d::Zero();
  Eigen::Vector3d floor_drift = drift;
  floor_drift(up_) = 0.0;
  const auto rigid = [&](const char* name, int k, const Eigen::Vector3d& velocity) {
    guess_ = now;
    for (int p = 0; p < joints_; ++p) guess_.segment<3>(3 * p) += k * velocity;
    add(seg.body[name], t, k, guess_, heading_rad_(t), nullptr);
  };
  for (int k = 1; k <= steps_; ++k) {
    add(seg.body["zero_velocity"], t, k, now, heading_rad_(t), nullptr);
    guess_ = now + k * rate;
    add(seg.body["constant_velocity"], t, k, guess_, heading_rad_(t) + k * turn, nullptr);
    rigid("constant_root_velocity", k, drift);
    rigid("floor_root_velocity", k, floor_drift);
  }
}

}  // namespace phasecast
