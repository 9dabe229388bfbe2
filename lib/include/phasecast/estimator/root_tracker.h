/// @file
/// The person's own root motion, on line (beyond the paper). A frame may carry the body
/// root's world pose; from two in a row come the six root motion channels (root_motion.h).
/// Offsets from the model's root motion r(phi, omega) (root_model.h) follow them. The forecast
/// integrates r + o over the horizon from the last pose:
///
///   (1) channels   c_t = [v_forward, v_lateral, yaw rate, height, pitch, roll] from the
///                  poses at t and t - dt                              (root_motion.h 3-6)
///   (2) offsets    o <- o + a (c_t - r(phi_t, omega_t) - o),   a = min(1, dt / tau), tau the
///                  turn's time constant for the yaw rate (a person turns a corner in a
///                  second) and the person's for the others (their speed, height, lean)
///   (3) spread     s2 <- s2 + a ((c_t - r(phi_t, omega_t) - o)^2 - s2), from the model's noise
///   (4) forecast   r_k = r(phi_t + omega_t k dt, omega_t) + o;
///                  psi_k = psi_{k-1} + yaw_k dt,  x_k = x_{k-1} + H(psi_k) [v_f, v_l]_k dt,
///                  the height read from r_k (the person's own, after (2))
///   (5) std        of x_k on the floor: sqrt(s2_vf + s2_vl) k dt, of psi_k: sqrt(s2_yaw) k dt.
///                  A speed error persists over half a second, so it grows with k, not sqrt(k).
///                  Of the height: sqrt(s2_height), the person's sway about their own cycle.
///
/// Without a pose (a source that sends none) the root starts at the origin, heading 0:
/// the trajectory is then in the body's own frame at the frame's time.
#pragma once

#include <Eigen/Core>
#include <memory>

#include "phasecast/model.h"

namespace phasecast {

struct RootTrackerConfig {
  double offset_time_s = 2.0;  ///< tau of (2) and (3) but for the yaw rate: a few cycles of a person's gait
  double turn_time_s = 0.3;    ///< tau of the yaw rate's offset: a turn is followed within a step
  double max_gap_s = 0.5;      ///< poses further apart than this give no channels (the step is not one frame's)
};

/// The body root's world pose: position (m) and orientation (local to world).
struct RootPose {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d orientation = Eigen::Matrix3d::Identity();
};

/// The root over the forecast's N steps.
struct RootForecast {
  Eigen::Matrix3Xd position_m;   ///< 3 x N, world frame (the body's, without a pose)
  Eigen::VectorXd heading_rad;   ///< N, about the up axis (root_motion.h (2)), unwrapped from the last
  Eigen::VectorXd position_sd_m; ///< N, per floor axis
  Eigen::VectorXd heading_sd_rad;///< N
  Eigen::VectorXd height_sd_m;   ///< N, along the up axis
  Eigen::MatrixXd channels;      ///< kRootMotionChannels x N: r_k of (4)
  void resize(int steps);
};

class RootTracker {
 public:
  /// Precondition: the model has root motion (throws Error otherwise).
  RootTracker(std::shared_ptr<const Model> model, const RootTrackerConfig& config);

  void reset();
  /// Whether a pose has been seen since the last reset (or drop_pose()), and when.
  bool has_pose() const { return has_pose_; }
  double pose_time_s() const { return t_s_; }
  /// Forget the last pose but not the person's offsets: the forecast starts from the
  /// origin again (a source that stopped sending its root).
  void drop_pose() { has_pose_ = false; }
  const Eigen::VectorXd& offsets() const { return offset_; }  ///< o, kRootMotionChannels
  const Eigen::VectorXd& spread() const { return spread2_; }  ///< s2, kRootMotionChannels

  /// A frame's pose at t_s, with the filter's phase and cadence (rad/s) after it: (1)-(3).
  void observe(double t_s, const RootPose& pose, double phi, double omega);

  /// (4)-(5) from phase phi and cadence omega (rad/s), N steps of dt_s, into `out`
  /// (resized only when N differs).
  void forecast(double phi, double omega, int steps, double dt_s, RootForecast& out) const;

 private:
  std::shared_ptr<const Model> model_;
  const RootModel& root_;
  RootTrackerConfig cfg_;
  bool has_pose_ = false;
  double t_s_ = 0.0;
  RootPose pose_;
  double heading_rad_ = 0.0;
  Eigen::VectorXd offset_, spread2_, channels_, mean_;  // kRootMotionChannels each
};

}  // namespace phasecast
