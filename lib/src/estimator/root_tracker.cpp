#include "phasecast/estimator/root_tracker.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "phasecast/error.h"

namespace phasecast {

void RootForecast::resize(int steps) {
  if (heading_rad.size() == steps) return;
  position_m.resize(3, steps);
  heading_rad.resize(steps);
  position_sd_m.resize(steps);
  heading_sd_rad.resize(steps);
  height_sd_m.resize(steps);
  channels.resize(kRootMotionChannels, steps);
}

namespace {

constexpr int kYawRate = 2, kHeight = 3;  // root_motion_channels() order

const RootModel& root_of(const Model& model) {
  if (!model.root_motion) throw Error("RootTracker: the model has no root motion (retrain it from trials with a skeleton)");
  return *model.root_motion;
}

}  // namespace

RootTracker::RootTracker(std::shared_ptr<const Model> model, const RootTrackerConfig& config)
    : model_(std::move(model)),
      root_(root_of(*model_)),
      cfg_(config),
      offset_(kRootMotionChannels),
      spread2_(kRootMotionChannels),
      channels_(kRootMotionChannels),
      mean_(kRootMotionChannels) {
  if (!(cfg_.offset_time_s > 0.0) || !(cfg_.turn_time_s > 0.0) || !(cfg_.max_gap_s > 0.0))
    throw Error(fmt::format("RootTracker: offset_time_s, turn_time_s and max_gap_s must be > 0, got {}, {} and {}",
                            cfg_.offset_time_s, cfg_.turn_time_s, cfg_.max_gap_s));
  reset();
}

void RootTracker::reset() {
  has_pose_ = false;
  offset_.setZero();
  spread2_ = root_.noise_var;
  pose_ = RootPose{};
  heading_rad_ = 0.0;
}

void RootTracker::observe(double t_s, const RootPose& pose, double phi, double omega) {
  const double dt = t_s - t_s_;
  if (has_pose_ && dt > 0.0 && dt <= cfg_.max_gap_s) {
    root_motion_step(root_.frame, pose_.position_m, pose_.orientation, pose.position_m, pose.orientation, dt, channels_);  // (1)
    root_.mean(phi, omega, mean_);
    for (int c = 0; c < kRootMotionChannels; ++c) {
      const double a = std::min(1.0, dt / (c == kYawRate ? cfg_.turn_time_s : cfg_.offset_time_s));
      const double e = channels_(c) - mean_(c) - offset_(c);
      offset_(c) += a * e;                                // (2)
      spread2_(c) += a * (e * e - spread2_(c));           // (3)
    }
  }
  has_pose_ = true;
  t_s_ = t_s;
  pose_ = pose;
  heading_rad_ = root_heading_rad(root_.frame, pose.orientation);
}

void RootTracker::forecast(double phi, double omega, int steps, double dt_s, RootForecast& out) const {
  out.resize(steps);
  const int up = static_cast<int>(root_.frame.up), a = (up + 1) % 3, b = (up + 2) % 3;  // the floor's axes
  Eigen::Vector3d x = has_pose_ ? pose_.position_m : Eigen::Vector3d::Zero();
  double psi = has_pose_ ? heading_rad_ : 0.0;
  const double sd_speed = std::sqrt(spread2_(0) + spread2_(1));
  const double sd_yaw = std::sqrt(spread2_(kYawRate)) * std::numbers::pi / 180.0;
  for (int k = 1; k <= steps; ++k) {
    auto r = out.channels.col(k - 1);
    root_.mean(phi + omega * k * dt_s, omega, r);  // (4)
    r += offset_;
    psi += r(kYawRate) * std::numbers::pi / 180.0 * dt_s;
    // H(psi) [v_f, v_l]: forward is (sin psi, cos psi) on the floor's (b, a) axes, left is u x forward.
    const double sf = std::sin(psi), cf = std::cos(psi);
    x(a) += (cf * r(0) - sf * r(1)) * dt_s;
    x(b) += (sf * r(0) + cf * r(1)) * dt_s;
    x(up) = r(kHeight);
    out.position_m.col(k - 1) = x;
    out.heading_rad(k - 1) = psi;
    out.position_sd_m(k - 1) = sd_speed * k * dt_s;  // (5)
    out.heading_sd_rad(k - 1) = sd_yaw * k * dt_s;
    out.height_sd_m(k - 1) = std::sqrt(spread2_(kHeight));
  }
}

}  // namespace phasecast
