#include "phasecast/reference_angles.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <fmt/format.h>

#include "phasecast/error.h"

namespace phasecast {

namespace {

/// Three rotation channels on distinct axes: the joints whose angles can be re-expressed.
bool convertible(const Skeleton& s, const SkeletonJoint& joint) {
  if (joint.rotation_channels.size() != 3) return false;
  int axes = 0;
  for (int c : joint.rotation_channels) axes |= 1 << static_cast<int>(s.channels[static_cast<size_t>(c)].axis);
  return axes == 7;
}

Eigen::Matrix3d product(const std::array<Axis, 3>& axes, const Eigen::Vector3d& v_deg) {
  return axis_rotation(axes[0], v_deg(0)) * axis_rotation(axes[1], v_deg(1)) * axis_rotation(axes[2], v_deg(2));
}

/// The rotation nearest (Frobenius) to a sum of rotations: U V^T of its SVD, det +1.
Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& sum) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

}  // namespace

Skeleton with_mean_references(const Skeleton& skeleton, const Eigen::MatrixXd& frames) {
  if (frames.rows() == 0 || frames.cols() != skeleton.channel_count())
    throw Error(fmt::format("with_mean_references: {} needs frames of {} channels, given {} x {}", skeleton.name,
                            skeleton.channel_count(), frames.rows(), frames.cols()));
  Skeleton out = skeleton;
  for (SkeletonJoint& joint : out.joints) {
    if (!joint.reference_rotation.isIdentity())
      throw Error(skeleton.name + ": joint '" + joint.name + "' already has a reference rotation");
    if (!convertible(out, joint)) continue;
    std::array<Axis, 3> axes{};
    for (size_t k = 0; k < 3; ++k) axes[k] = out.channels[static_cast<size_t>(joint.rotation_channels[k])].axis;
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (Eigen::Index t = 0; t < frames.rows(); ++t) {
      const Eigen::Vector3d v(frames(t, joint.rotation_channels[0]), frames(t, joint.rotation_channels[1]),
                              frames(t, joint.rotation_channels[2]));
      sum += joint.pre_rotation * product(axes, v) * joint.pre_rotation.transpose();  // L_j
    }
    joint.reference_rotation = nearest_rotation(sum);
  }
  out.validate();
  return out;
}

ReferenceAngles::ReferenceAngles(const Skeleton& skeleton, const std::vector<std::string>& layout) {
  std::unordered_map<std::string, Eigen::Index> column;
  for (size_t i = 0; i < layout.size(); ++i)
    if (!column.emplace(layout[i], static_cast<Eigen::Index>(i)).second)
      throw Error("ReferenceAngles: channel '" + layout[i] + "' is given twice");
  for (const SkeletonJoint& joint : skeleton.joints) {
    if (joint.reference_rotation.isIdentity(0.0) || !convertible(skeleton, joint)) continue;
    Joint j;
    bool all = true;
    for (size_t k = 0; k < 3; ++k) {
      const SkeletonChannel& ch = skeleton.channels[static_cast<size_t>(joint.rotation_channels[k])];
      const auto it = column.find(ch.name);
      all = all && it != column.end();
      if (it != column.end()) j.column[k] = it->second;
      j.axis[k] = ch.axis;
    }
    if (!all) continue;
    j.from_file = joint.pre_rotation.transpose() * joint.reference_rotation.transpose() * joint.pre_rotation;
    joints_.push_back(j);
  }
}

void ReferenceAngles::convert(Eigen::Ref<Eigen::VectorXd> q, bool to_reference) const {
  for (const Joint& j : joints_) {
    const Eigen::Vector3d v(q(j.column[0]), q(j.column[1]), q(j.column[2]));
    Eigen::Vector3d out = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    if (v.allFinite()) {
      const Eigen::Matrix3d p = to_reference ? j.from_file : Eigen::Matrix3d(j.from_file.transpose());
      out = euler_angles_deg(p * product(j.axis, v), j.axis);
    }
    for (size_t k = 0; k < 3; ++k) q(j.column[k]) = out(static_cast<Eigen::Index>(k));
  }
}

void ReferenceAngles::from_file(Eigen::Ref<Eigen::VectorXd> q) const { convert(q, true); }
void ReferenceAngles::to_file(Eigen::Ref<Eigen::VectorXd> q) const { convert(q, false); }

ReferenceAngles reference_angles_of(const Model& model) {
  return model.skeleton ? ReferenceAngles(*model.skeleton, model.channels) : ReferenceAngles();
}

void ReferenceAngles::convert_rows(Eigen::Ref<Eigen::MatrixXd> frames, bool to_reference) const {
  if (identity()) return;
  Eigen::VectorXd row(frames.cols());
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    row = frames.row(t).transpose();
    convert(row, to_reference);
    frames.row(t) = row.transpose();
  }
}

void ReferenceAngles::from_file_rows(Eigen::Ref<Eigen::MatrixXd> frames) const { convert_rows(frames, true); }
void ReferenceAngles::to_file_rows(Eigen::Ref<Eigen::MatrixXd> frames) const { convert_rows(frames, false); }

}  // namespace phasecast
