/// @file
/// The root's motion as a planner reads it: over the floor, in the person's heading frame.
///
/// The body root is the last joint of the root chain (the root and its single-child
/// descendants: CMU's `root`, Bandai's `Hips` under `joint_Root`), whose world pose is the
/// forward kinematics of the whole chain. The floor is the plane normal to the up axis u
/// (Y in BVH and in CMU's ASF). Per frame t, from the body root's world position x_t (m)
/// and orientation W_t:
///
///   (1) forward    f_t = W_t f, its part on the floor normalised: the heading direction,
///                  f the body root's forward axis in its own frame (RootFrame)
///   (2) heading    psi_t = the angle of f_t about u, from the world's forward axis
///   (3) velocity   [v_forward, v_lateral] = the floor part of (x_t - x_{t-1}) / dt on
///                  f_t and on u x f_t (the person's left, in a right-handed world) (m/s)
///   (4) yaw rate   (psi_t - psi_{t-1}) / dt, wrapped to (-pi, pi] before dividing  (deg/s)
///   (5) height     u . x_t                                                      (m)
///   (6) tilt       pitch = asin(u . W_t f), roll = asin(u . W_t l), l the body root's
///                  lateral axis in its own frame (RootFrame)                   (deg)
///
/// f and l are not read from a file, because capture systems orient their roots every
/// which way: they are learned from training frames as the body root's mean direction of
/// travel in its own frame (central differences), and the mean of u x that direction (l
/// orthogonalised to f).
/// (3) and (4) are backward differences, as a stream has them on arrival; frame 0 takes
/// frame 1's.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "phasecast/skeleton.h"

namespace phasecast {

/// The body root of a skeleton, and its axes.
struct RootFrame {
  int joint = 0;                                       ///< the body root, index into Skeleton::joints
  Axis up = Axis::y;                                   ///< u
  Eigen::Vector3d forward_local = Eigen::Vector3d::UnitZ();  ///< f, unit, in the body root's frame
  Eigen::Vector3d lateral_local = Eigen::Vector3d::UnitX();  ///< l, unit, orthogonal to f
};

/// The root chain's last joint: the root, then while a joint has exactly one child (end
/// sites counted), that child.
int body_root_joint(const Skeleton& skeleton);

/// The channels of the root chain, in skeleton order: what a pose frame's `root` carries.
std::vector<int> root_chain_channels(const Skeleton& skeleton);

/// One take's frames (frames x skeleton channels, skeleton_frames) and their rate.
struct TimedFrames {
  Eigen::MatrixXd frames;
  double rate_hz = 0.0;
};

/// f and l learned from `takes` of `skeleton`. Frames where the body root moves slower
/// than `min_speed_m_s` over the floor do not count. Throws Error when no frame moves
/// that fast, or when the mean direction of travel is shorter than half a unit in the
/// root's frame (a person who walks forwards and backwards as much, or turns round).
RootFrame learn_root_frame(const Skeleton& skeleton, const std::vector<TimedFrames>& takes, Axis up = Axis::y,
                           double min_speed_m_s = 0.2);

/// The body root's world pose: position (m) and orientation (local to world).
struct RootPose {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d orientation = Eigen::Matrix3d::Identity();
};

/// The body root's world pose in every frame of `frames` (T x skeleton channels): T x 12,
/// its position (m) then its orientation, column-major. Rows resample linearly.
Eigen::MatrixXd body_root_poses(const Skeleton& skeleton, const Eigen::MatrixXd& frames);

/// Row t of body_root_poses, its orientation made orthonormal again (the nearest rotation,
/// after a linear resampling).
RootPose root_pose_row(const Eigen::MatrixXd& poses, Eigen::Index t);

/// Root motion channels (3)-(6), in this order.
inline const std::vector<std::string>& root_motion_channels() {
  static const std::vector<std::string> names = {"root.forward_m_s", "root.lateral_m_s", "root.yaw_rate_deg_s",
                                                 "root.height_m",    "root.pitch_deg",   "root.roll_deg"};
  return names;
}
inline constexpr int kRootMotionChannels = 6;

/// (1)-(2): the heading (rad, (-pi, pi]) of a body root with this world orientation.
double root_heading_rad(const RootFrame& root, const Eigen::Matrix3d& orientation);

/// The inverse of (1), (2) and (6): the body root's world orientation whose forward axis f
/// lies on heading `heading_rad`, tilted up by `pitch_deg`, and whose lateral axis l is
/// tilted up by `roll_deg`:
///
///   h = cos psi e_a + sin psi e_b (the floor's axes after u), g = u x h
///   F = cos p h + sin p u,  L = sqrt(1 - s^2) g + s (cos p u - sin p h),  s = sin r / cos p
///   W = [F, L, F x L] [f, l, f x l]^T
///
/// so that root_heading_rad(W) = psi, asin(u . W f) = p and asin(u . W l) = r, with l on
/// the side of g (the person's left, as in walking). Preconditions: |pitch| < 90 and
/// |sin r| <= cos p (a lateral axis that can tilt that far); throws Error naming them.
Eigen::Matrix3d root_orientation(const RootFrame& root, double heading_rad, double pitch_deg, double roll_deg);

/// (3)-(6) of the step from the body root's world pose (from_m, from) to (to_m, to) over
/// dt_s, into `channels` (kRootMotionChannels, in root_motion_channels() order). Allocates
/// nothing.
void root_motion_step(const RootFrame& root, const Eigen::Vector3d& from_m, const Eigen::Matrix3d& from,
                      const Eigen::Vector3d& to_m, const Eigen::Matrix3d& to, double dt_s,
                      Eigen::Ref<Eigen::VectorXd> channels);

/// Heading (rad, (-pi, pi]) and root motion channels per frame of `frames` (frames x
/// skeleton channels at `rate_hz`): T x (1 + kRootMotionChannels), column 0 the heading.
/// Precondition: at least 2 frames.
Eigen::MatrixXd root_motion(const Skeleton& skeleton, const RootFrame& root, const Eigen::MatrixXd& frames,
                            double rate_hz);

}  // namespace phasecast
