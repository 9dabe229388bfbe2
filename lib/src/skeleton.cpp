#include "phasecast/skeleton.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include <fmt/format.h>

#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "portable_math.h"

namespace phasecast {

namespace {


const char* axis_name(Axis a) { return a == Axis::x ? "x" : a == Axis::y ? "y" : "z"; }

/// Whether joint j's parent is j - 1 or an ancestor of j - 1: the joints are in
/// depth-first order exactly when this holds for every j > 0.
bool parent_on_stack(const Skeleton& s, int j) {
  for (int q = j - 1; q >= 0; q = s.joints[static_cast<size_t>(q)].parent)
    if (q == s.joints[static_cast<size_t>(j)].parent) return true;
  return false;
}

void validate_joint(const Skeleton& s, int j) {
  const SkeletonJoint& joint = s.joints[static_cast<size_t>(j)];
  const std::string where = s.name + ": joint '" + joint.name + "'";
  if (j == 0 && joint.parent != -1) throw Error(where + " is first, so it must be the root (parent -1)");
  if (j > 0 && (joint.parent < 0 || joint.parent >= j || !parent_on_stack(s, j)))
    throw Error(fmt::format("{}: parent {} breaks the depth-first order (joint {})", where, joint.parent, j));
  if (!joint.offset_m.allFinite()) throw Error(where + ": offset is not finite");
  for (const auto& [what, r] : {std::pair{"pre-rotation", &joint.pre_rotation}, std::pair{"reference rotation", &joint.reference_rotation}}) {
    const double orthonormal_error = (r->transpose() * *r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (!(orthonormal_error < 1e-9) || !(r->determinant() > 0))
      throw Error(fmt::format("{}: {} is not a rotation (|R^T R - I| = {:.3g})", where, what, orthonormal_error));
  }
  if (joint.end_site && (!joint.rotation_channels.empty() || joint.translation_channel != std::array<int, 3>{-1, -1, -1}))
    throw Error(where + " is an end site, which carries no channels");
}

/// Each channel is named `<joint>.<dof>` and referenced once, by its own joint, in its role.
void validate_channels(const Skeleton& s) {
  std::vector<int> references(s.channels.size(), 0);
  for (int j = 0; j < s.joint_count(); ++j) {
    const SkeletonJoint& joint = s.joints[static_cast<size_t>(j)];
    auto refer = [&](int c, bool rotation, int axis) {
      if (c < 0 || c >= s.channel_count())
        throw Error(fmt::format("{}: joint '{}' refers to channel {} of {}", s.name, joint.name, c, s.channel_count()));
      const SkeletonChannel& ch = s.channels[static_cast<size_t>(c)];
      if (ch.joint != j || ch.rotation != rotation || (axis >= 0 && static_cast<int>(ch.axis) != axis))
        throw Error(s.name + ": channel '" + ch.name + "' is not what joint '" + joint.name + "' takes it for");
      ++references[static_cast<size_t>(c)];
    };
    for (int k = 0; k < 3; ++k)
      if (joint.translation_channel[static_cast<size_t>(k)] >= 0) refer(joint.translation_channel[static_cast<size_t>(k)], false, k);
    for (int c : joint.rotation_channels) refer(c, true, -1);
  }
  std::set<std::string> names;
  for (size_t c = 0; c < s.channels.size(); ++c) {
    const SkeletonChannel& ch = s.channels[c];
    if (references[c] != 1) throw Error(fmt::format("{}: channel '{}' is used {} times, not once", s.name, ch.name, references[c]));
    const std::string expected = s.joints[static_cast<size_t>(ch.joint)].name + "." + (ch.rotation ? "r" : "t") + axis_name(ch.axis);
    if (ch.name != expected) throw Error(s.name + ": channel '" + ch.name + "' should be named '" + expected + "'");
    if (!names.insert(ch.name).second) throw Error(s.name + ": channel '" + ch.name + "' is given twice");
  }
}

}  // namespace

int Skeleton::find_joint(std::string_view joint_name) const {
  for (size_t j = 0; j < joints.size(); ++j)
    if (joints[j].name == joint_name) return static_cast<int>(j);
  return -1;
}

int Skeleton::find_channel(std::string_view channel_name) const {
  for (size_t c = 0; c < channels.size(); ++c)
    if (channels[c].name == channel_name) return static_cast<int>(c);
  return -1;
}

void Skeleton::validate() const {
  if (joints.empty()) throw Error(name + ": skeleton has no joints");
  if (!(length_unit_m > 0) || !std::isfinite(length_unit_m))
    throw Error(fmt::format("{}: length unit must be a positive number of metres, got {}", name, length_unit_m));
  std::set<std::string> joint_names;
  for (int j = 0; j < joint_count(); ++j) {
    validate_joint(*this, j);
    if (!joint_names.insert(joints[static_cast<size_t>(j)].name).second)
      throw Error(name + ": joint '" + joints[static_cast<size_t>(j)].name + "' is given twice");
  }
  std::vector<int> end(joints.size());
  for (int j = joint_count() - 1; j >= 0; --j) end[static_cast<size_t>(j)] = std::max(end[static_cast<size_t>(j)], j + 1);
  for (int j = joint_count() - 1; j > 0; --j) {
    const auto p = static_cast<size_t>(joints[static_cast<size_t>(j)].parent);
    end[p] = std::max(end[p], end[static_cast<size_t>(j)]);
  }
  for (size_t j = 0; j < joints.size(); ++j)
    if (joints[j].subtree_end != end[j])
      throw Error(fmt::format("{}: joint '{}' has subtree_end {}, its descendants end at {}", name, joints[j].name,
                              joints[j].subtree_end, end[j]));
  validate_channels(*this);
  if (rest_values.size() != channel_count() || !rest_values.allFinite())
    throw Error(fmt::format("{}: rest values must be {} finite numbers, got {}", name, channel_count(), rest_values.size()));
}

bool repeats_a_point(const Skeleton& s, int joint, int first) {
  constexpr double kSamePointM = 1e-9;  // offsets this close are one point written twice
  const auto translated = [](const SkeletonJoint& j) {
    return std::any_of(j.translation_channel.begin(), j.translation_channel.end(), [](int c) { return c >= 0; });
  };
  const SkeletonJoint& j = s.joints[static_cast<size_t>(joint)];
  if (joint == first || translated(j)) return false;
  if (j.offset_m.norm() <= kSamePointM) return true;
  for (int k = first + 1; k < joint; ++k) {
    const SkeletonJoint& sibling = s.joints[static_cast<size_t>(k)];
    if (sibling.parent == j.parent && !translated(sibling) && (sibling.offset_m - j.offset_m).norm() <= kSamePointM)
      return true;
  }
  return false;
}

void finish_skeleton(Skeleton& s) {
  for (int j = s.joint_count() - 1; j >= 0; --j) {
    SkeletonJoint& joint = s.joints[static_cast<size_t>(j)];
    joint.subtree_end = j + 1;
    for (int d = j + 1; d < s.joint_count() && s.joints[static_cast<size_t>(d)].parent >= j; ++d)
      if (s.joints[static_cast<size_t>(d)].parent == j) joint.subtree_end = s.joints[static_cast<size_t>(d)].subtree_end;
  }
  s.rest_values = Eigen::VectorXd::Zero(s.channel_count());
  for (const SkeletonJoint& joint : s.joints)
    for (int k = 0; k < 3; ++k)
      if (const int c = joint.translation_channel[static_cast<size_t>(k)]; c >= 0)
        s.rest_values(c) = joint.offset_m(k) / s.length_unit_m;
}

void SkeletonPose::resize(const Skeleton& skeleton) {
  positions_m.setZero(3, skeleton.joint_count());
  orientations.assign(skeleton.joints.size(), Eigen::Matrix3d::Identity());
  channel_axes_world.setZero(3, skeleton.channel_count());
}

Eigen::Matrix3d axis_rotation(Axis axis, double angle_deg) {
  // Portable sin and cos: a model trained through forward kinematics (its root motion) is
  // the same on every CPU.
  const double a = angle_deg * kRadPerDeg, s = portable::sin(a), c = portable::cos(a);
  const int i = static_cast<int>(axis), j = (i + 1) % 3, k = (i + 2) % 3;
  Eigen::Matrix3d r = Eigen::Matrix3d::Zero();
  r(i, i) = 1.0;
  r(j, j) = r(k, k) = c;
  r(j, k) = -s;
  r(k, j) = s;
  return r;
}

Eigen::Vector3d euler_angles_deg(const Eigen::Matrix3d& rotation, const std::array<Axis, 3>& order) {
  const int a0 = static_cast<int>(order[0]), a1 = static_cast<int>(order[1]), a2 = static_cast<int>(order[2]);
  if (a0 == a1 || a1 == a2 || a0 == a2)
    throw Error(fmt::format("euler_angles_deg: the axes must be distinct, got {}{}{}", axis_name(order[0]),
                            axis_name(order[1]), axis_name(order[2])));
  // R = R_i(a) R_j(b) R_k(c): sin b = e R_ik, with e = +1 for an even permutation (i, j, k)
  // of (x, y, z) and -1 for an odd one (Shoemake, Graphics Gems IV, "Euler angle conversion").
  const double e = (a1 - a0 + 3) % 3 == 1 ? 1.0 : -1.0;
  const Eigen::Matrix3d& r = rotation;
  const double b = portable::asin(std::clamp(e * r(a0, a2), -1.0, 1.0));
  const double a = portable::atan2(-e * r(a1, a2), r(a2, a2));
  const double c = portable::atan2(-e * r(a0, a1), r(a0, a0));
  return Eigen::Vector3d(a, b, c) / kRadPerDeg;
}

void forward_kinematics(const Skeleton& skeleton, const Eigen::Ref<const Eigen::VectorXd>& values, SkeletonPose& pose) {
  if (values.size() != skeleton.channel_count() || pose.positions_m.cols() != skeleton.joint_count() ||
      pose.channel_axes_world.cols() != skeleton.channel_count())
    throw Error(fmt::format("forward_kinematics: {} has {} channels and {} joints, given {} values and a pose of {} joints",
                            skeleton.name, skeleton.channel_count(), skeleton.joint_count(), values.size(),
                            pose.positions_m.cols()));
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const SkeletonJoint& joint = skeleton.joints[static_cast<size_t>(j)];
    const Eigen::Matrix3d parent_rotation =
        joint.parent < 0 ? Eigen::Matrix3d::Identity() : pose.orientations[static_cast<size_t>(joint.parent)];
    const Eigen::Vector3d parent_position =
        joint.parent < 0 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(pose.positions_m.col(joint.parent));
    // t_j: the offset, with each axis a translation channel gives replaced by its value.
    Eigen::Vector3d translation_m = joint.offset_m;
    for (int k = 0; k < 3; ++k) {
      if (const int c = joint.translation_channel[static_cast<size_t>(k)]; c >= 0) {
        translation_m(k) = values(c) * skeleton.length_unit_m;
        pose.channel_axes_world.col(c) = parent_rotation.col(k) * skeleton.length_unit_m;
      }
    }
    pose.positions_m.col(j) = parent_position + parent_rotation * translation_m;
    // W_j = W_p Q C R_a1(v_1) R_a2(v_2) ... C^T; a channel's world axis is the product so far
    // applied to its unit axis.
    Eigen::Matrix3d rotation = parent_rotation * joint.reference_rotation * joint.pre_rotation;
    for (int c : joint.rotation_channels) {
      const Axis axis = skeleton.channels[static_cast<size_t>(c)].axis;
      pose.channel_axes_world.col(c) = rotation.col(static_cast<int>(axis));
      rotation = rotation * axis_rotation(axis, values(c));
    }
    pose.orientations[static_cast<size_t>(j)] = rotation * joint.pre_rotation.transpose();
  }
}

void position_jacobian(const Skeleton& skeleton, const SkeletonPose& pose, Eigen::Ref<Eigen::MatrixXd> dx_dv) {
  if (dx_dv.rows() != 3 * skeleton.joint_count() || dx_dv.cols() != skeleton.channel_count())
    throw Error(fmt::format("position_jacobian: {} needs a {} x {} matrix, given {} x {}", skeleton.name,
                            3 * skeleton.joint_count(), skeleton.channel_count(), dx_dv.rows(), dx_dv.cols()));
  dx_dv.setZero();
  for (int c = 0; c < skeleton.channel_count(); ++c) {
    const SkeletonChannel& channel = skeleton.channels[static_cast<size_t>(c)];
    const SkeletonJoint& joint = skeleton.joints[static_cast<size_t>(channel.joint)];
    const Eigen::Vector3d axis = pose.channel_axes_world.col(c);
    if (!channel.rotation) {
      // A translation moves the joint and everything below it rigidly: dx/dv = W_p e_k unit.
      for (int d = channel.joint; d < joint.subtree_end; ++d) dx_dv.block<3, 1>(3 * d, c) = axis;
      continue;
    }
    // A rotation about world axis u at x_j moves a descendant d by u x (x_d - x_j) per radian.
    const Eigen::Vector3d pivot = pose.positions_m.col(channel.joint);
    for (int d = channel.joint + 1; d < joint.subtree_end; ++d)
      dx_dv.block<3, 1>(3 * d, c) = kRadPerDeg * axis.cross(Eigen::Vector3d(pose.positions_m.col(d)) - pivot);
  }
}

}  // namespace phasecast
