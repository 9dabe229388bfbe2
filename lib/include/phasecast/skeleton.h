/// @file
/// A kinematic skeleton, whatever file it came from (ASF or BVH), and its forward
/// kinematics: where every joint is in metres for one frame of channel values, and how
/// those positions move with each channel (the Jacobian).
///
/// Model (docs/algorithm.md, section 8). Joints are listed parents first, in depth-first
/// order, so a joint's descendants are the joints after it up to `subtree_end`. Joint j
/// has a rest offset o_j (m) from its parent p, in the parent's frame, and channels:
///
///   local rotation   L_j = Q_j C_j R_a1(v_1) R_a2(v_2) ... C_j^T  (elementary rotations
///                                                                 in multiplication order)
///   world rotation   W_j = W_p L_j                              (W of the root's parent = I)
///   world position   x_j = x_p + W_p t_j,  t_j = o_j with each axis a translation channel
///                                          gives replaced by that channel's value (m)
///
/// C_j is a constant pre-rotation: the identity for BVH, the `axis` of an ASF bone. Q_j is
/// the reference the angles are measured from: the identity for a file's own angles, a
/// mean orientation for a model's (reference_angles.h). Where
/// a joint has translation channels their values replace its offset (BVH position
/// channels and the ASF root); they never add to it.
///
/// Channel naming, one convention for every format: `<joint>.<dof>`, dof one of
/// rx ry rz (degrees) and tx ty tz (the skeleton's length unit). The joint name is the
/// ASF bone or BVH joint name as written, dots and spaces included; the dof is what
/// follows the last dot. End sites carry no channels.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace phasecast {

enum class Axis : std::uint8_t { x = 0, y = 1, z = 2 };

struct SkeletonChannel {
  std::string name;       ///< `<joint>.<dof>`, e.g. "Hips.rz", "lfemur.rx"
  int joint = 0;          ///< index into Skeleton::joints
  bool rotation = true;   ///< degrees; else a translation in Skeleton::length_unit_m
  Axis axis = Axis::x;
};

struct SkeletonJoint {
  std::string name;
  int parent = -1;                                     ///< -1 for the root
  int subtree_end = 0;                                 ///< one past the last descendant
  bool end_site = false;                               ///< a bone's end: no channels
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();  ///< o_j, from the parent, in its frame
  Eigen::Matrix3d pre_rotation = Eigen::Matrix3d::Identity();  ///< C_j (orthonormal)
  Eigen::Matrix3d reference_rotation = Eigen::Matrix3d::Identity();  ///< Q_j (orthonormal)
  std::array<int, 3> translation_channel{-1, -1, -1};  ///< channel of tx, ty, tz; -1: the offset's
  std::vector<int> rotation_channels;                  ///< in multiplication order (left first)
};

struct Skeleton {
  std::string name;    ///< where it came from, for messages
  std::vector<SkeletonJoint> joints;
  std::vector<SkeletonChannel> channels;
  double length_unit_m = 1.0;  ///< metres per unit of a translation channel's value
  /// Per channel, the value it takes when a frame does not give it: the rest offset for a
  /// translation (in length units), 0 for a rotation. Size channels.
  Eigen::VectorXd rest_values;

  int joint_count() const { return static_cast<int>(joints.size()); }
  int channel_count() const { return static_cast<int>(channels.size()); }
  /// Index of the joint or channel with this name, or -1.
  int find_joint(std::string_view joint_name) const;
  int find_channel(std::string_view channel_name) const;

  /// Throws Error naming the first fault: a parent that does not come before its child,
  /// a subtree_end out of place, a channel whose joint or role disagrees, a pre-rotation
  /// that is not orthonormal, a value that is not finite, a duplicate name.
  void validate() const;
};

/// Set every joint's subtree_end from the parents (joints in depth-first order) and
/// rest_values from the offsets. Builders call it last.
void finish_skeleton(Skeleton& skeleton);

/// Whether `joint` is always placed where its parent or an earlier sibling (among the
/// joints from `first` on) is, whatever the channel values: it has no translation channel,
/// and a zero offset or the sibling's. ASF's hip joints start at the root and its clavicles
/// where the lower neck does; a BVH end site often sits on its joint. An MPJPE counts such
/// a point once.
bool repeats_a_point(const Skeleton& skeleton, int joint, int first = 0);

/// Where every joint is for one frame. Sized once for a skeleton; forward_kinematics then
/// fills it without allocating.
struct SkeletonPose {
  Eigen::Matrix3Xd positions_m;              ///< 3 x joints, world frame, metres
  std::vector<Eigen::Matrix3d> orientations; ///< per joint, W_j
  /// 3 x channels: a rotation channel's axis in the world frame (unit); a translation
  /// channel's direction in the world frame times length_unit_m.
  Eigen::Matrix3Xd channel_axes_world;

  SkeletonPose() = default;
  explicit SkeletonPose(const Skeleton& skeleton) { resize(skeleton); }
  void resize(const Skeleton& skeleton);
};

/// The pose for one frame of `values` (size channels; degrees and length units).
/// Precondition: pose sized for the skeleton (throws Error naming both sizes otherwise).
void forward_kinematics(const Skeleton& skeleton, const Eigen::Ref<const Eigen::VectorXd>& values,
                        SkeletonPose& pose);

/// d x / d v at `pose` (from forward_kinematics): (3 joints) x channels, row 3 j + k the
/// k-th coordinate of joint j; metres per degree for a rotation channel, metres per length
/// unit for a translation. Precondition: the output has that shape.
void position_jacobian(const Skeleton& skeleton, const SkeletonPose& pose,
                       Eigen::Ref<Eigen::MatrixXd> dx_dv);

/// The elementary rotation about `axis` by `angle_deg`.
Eigen::Matrix3d axis_rotation(Axis axis, double angle_deg);

/// Angles (degrees) of three distinct axes with R = R_a0(v0) R_a1(v1) R_a2(v2), the middle
/// one in [-90, 90] and the others in (-180, 180]: near the identity all three are small.
Eigen::Vector3d euler_angles_deg(const Eigen::Matrix3d& rotation, const std::array<Axis, 3>& order);

}  // namespace phasecast
