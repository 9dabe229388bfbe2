// Skeletons built by hand for tests: joints appended parents first, then finished.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "phasecast/skeleton.h"

namespace phasecast::test {

/// Appends joint `name` under `parent` with channels (e.g. "tx", "rz", "rx") in the
/// listed multiplication order.
inline int add_joint(Skeleton& s, const std::string& name, int parent, const Eigen::Vector3d& offset_m,
              const std::vector<std::string>& dofs, const Eigen::Matrix3d& pre = Eigen::Matrix3d::Identity()) {
  const int j = s.joint_count();
  SkeletonJoint joint;
  joint.name = name;
  joint.parent = parent;
  joint.offset_m = offset_m;
  joint.pre_rotation = pre;
  joint.end_site = dofs.empty() && name.ends_with("_end");
  s.joints.push_back(joint);
  for (const auto& dof : dofs) {
    const int c = s.channel_count();
    const Axis axis = static_cast<Axis>(dof[1] - 'x');
    s.channels.push_back({name + "." + dof, j, dof[0] == 'r', axis});
    if (dof[0] == 'r') s.joints.back().rotation_channels.push_back(c);
    else s.joints.back().translation_channel[static_cast<size_t>(axis)] = c;
  }
  return j;
}

inline Skeleton finished(Skeleton s) {
  finish_skeleton(s);
  s.validate();
  return s;
}

/// The skeleton of synthetic.h's clips: a root with six channels and two legs of two
/// bones, bone0 .. bone3, each turned by rx, ry and rz (make_clip's joint channels).
inline std::shared_ptr<const Skeleton> synthetic_skeleton() {
  Skeleton sk;
  sk.name = "synthetic";
  add_joint(sk, "root", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "rx", "ry", "rz"});
  for (int b = 0; b < 4; ++b) {
    std::string name = "bone";  // not "bone" + to_string: GCC 12 warns of a false overlap (-Wrestrict)
    name += std::to_string(b);
    add_joint(sk, name, b % 2 == 0 ? 0 : b, {0, -0.2, 0}, {"rx", "ry", "rz"});
  }
  return std::make_shared<const Skeleton>(finished(sk));
}

}  // namespace phasecast::test
