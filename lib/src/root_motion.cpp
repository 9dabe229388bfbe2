#include "phasecast/root_motion.h"

#include <fmt/format.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "portable_math.h"

namespace phasecast {

namespace {


Eigen::Vector3d unit_axis(Axis a) { return Eigen::Vector3d::Unit(static_cast<int>(a)); }

/// v with its component along u removed.
Eigen::Vector3d on_floor(const Eigen::Vector3d& v, const Eigen::Vector3d& u) { return v - u.dot(v) * u; }

/// (2): the angle about u from the floor axis after u (Z for Y up) towards the next (X).
double heading_rad(const Eigen::Vector3d& forward, Axis up) {
  const int k = static_cast<int>(up);
  return portable::atan2(forward((k + 2) % 3), forward((k + 1) % 3));
}

/// The body root's world position and orientation in every frame.
struct RootPath {
  std::vector<Eigen::Vector3d> position_m;
  std::vector<Eigen::Matrix3d> orientation;
};

RootPath root_path(const Skeleton& skeleton, int joint, const Eigen::MatrixXd& frames) {
  if (frames.cols() != skeleton.channel_count())
    throw Error(fmt::format("root motion: frames have {} channels, the skeleton {} has {}", frames.cols(), skeleton.name,
                            skeleton.channel_count()));
  SkeletonPose pose(skeleton);
  RootPath path;
  path.position_m.reserve(static_cast<size_t>(frames.rows()));
  path.orientation.reserve(static_cast<size_t>(frames.rows()));
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    forward_kinematics(skeleton, frames.row(t).transpose(), pose);
    path.position_m.push_back(pose.positions_m.col(joint));
    path.orientation.push_back(pose.orientations[static_cast<size_t>(joint)]);
  }
  return path;
}

}  // namespace

int body_root_joint(const Skeleton& skeleton) {
  int j = 0;
  for (;;) {
    int children = 0, child = -1;
    for (int d = j + 1; d < skeleton.joints[static_cast<size_t>(j)].subtree_end; ++d)
      if (skeleton.joints[static_cast<size_t>(d)].parent == j) ++children, child = d;
    if (children != 1 || skeleton.joints[static_cast<size_t>(child)].end_site) return j;
    j = child;
  }
}

std::vector<int> root_chain_channels(const Skeleton& skeleton) {
  const int body = body_root_joint(skeleton);
  std::vector<int> out;
  for (int c = 0; c < skeleton.channel_count(); ++c)
    if (skeleton.channels[static_cast<size_t>(c)].joint <= body) out.push_back(c);  // the chain is joints 0..body
  return out;
}

RootFrame learn_root_frame(const Skeleton& skeleton, const std::vector<TimedFrames>& takes, Axis up,
                           double min_speed_m_s) {
  RootFrame root;
  root.joint = body_root_joint(skeleton);
  root.up = up;
  const Eigen::Vector3d u = unit_axis(up);
  Eigen::Vector3d forward = Eigen::Vector3d::Zero(), lateral = Eigen::Vector3d::Zero();
  int moving = 0;
  for (const auto& [frames, rate_hz] : takes) {
    const RootPath path = root_path(skeleton, root.joint, frames);
    for (size_t t = 1; t + 1 < path.position_m.size(); ++t) {  // central differences: the tangent at t
      const Eigen::Vector3d step = on_floor(path.position_m[t + 1] - path.position_m[t - 1], u) * (rate_hz / 2.0);
      if (step.norm() < min_speed_m_s) continue;
      const Eigen::Vector3d travel = step.normalized();
      forward += path.orientation[t].transpose() * travel;  // in the body root's own frame
      lateral += path.orientation[t].transpose() * u.cross(travel);
      ++moving;
    }
  }
  if (moving == 0)
    throw Error(fmt::format("root motion: the body root ({}) never moves faster than {} m/s over the floor",
                            skeleton.joints[static_cast<size_t>(root.joint)].name, min_speed_m_s));
  if (forward.norm() < 0.5 * moving)  // a forward walker has nearly 1; one who paces, near 0
    throw Error(fmt::format("root motion: the body root's direction of travel has no consistent forward axis "
                            "(mean length {:.3f} over {} moving frames)",
                            forward.norm() / moving, moving));
  root.forward_local = forward.normalized();
  root.lateral_local = (lateral - root.forward_local.dot(lateral) * root.forward_local).normalized();
  return root;
}

double root_heading_rad(const RootFrame& root, const Eigen::Matrix3d& orientation) {
  const Eigen::Vector3d u = unit_axis(root.up);
  return heading_rad(on_floor(orientation * root.forward_local, u).normalized(), root.up);  // (1), (2)
}

Eigen::Matrix3d root_orientation(const RootFrame& root, double heading_rad, double pitch_deg, double roll_deg) {
  const double p = pitch_deg / kDegPerRad, s = std::sin(roll_deg / kDegPerRad) / std::cos(p);
  if (!(std::abs(pitch_deg) < 90.0) || !(std::abs(s) <= 1.0))
    throw Error(fmt::format("root_orientation: pitch {} deg and roll {} deg do not make an orientation "
                            "(|pitch| < 90 and |sin roll| <= cos pitch)",
                            pitch_deg, roll_deg));
  const int k = static_cast<int>(root.up);
  const Eigen::Vector3d u = unit_axis(root.up);
  const Eigen::Vector3d h = std::cos(heading_rad) * Eigen::Vector3d::Unit((k + 1) % 3) +
                            std::sin(heading_rad) * Eigen::Vector3d::Unit((k + 2) % 3);
  const Eigen::Vector3d F = std::cos(p) * h + std::sin(p) * u;
  const Eigen::Vector3d L = std::sqrt(1.0 - s * s) * u.cross(h) + s * (std::cos(p) * u - std::sin(p) * h);
  Eigen::Matrix3d world, local;
  world << F, L, F.cross(L);
  local << root.forward_local, root.lateral_local, root.forward_local.cross(root.lateral_local);
  return world * local.transpose();
}

void root_motion_step(const RootFrame& root, const Eigen::Vector3d& from_m, const Eigen::Matrix3d& from,
                      const Eigen::Vector3d& to_m, const Eigen::Matrix3d& to, double dt_s,
                      Eigen::Ref<Eigen::VectorXd> channels) {
  const Eigen::Vector3d u = unit_axis(root.up);
  const Eigen::Vector3d f = on_floor(to * root.forward_local, u).normalized();  // (1)
  const Eigen::Vector3d v = on_floor(to_m - from_m, u) / dt_s;                  // (3)
  channels(0) = v.dot(f);
  channels(1) = v.dot(u.cross(f));
  const double turn = heading_rad(f, root.up) - root_heading_rad(root, from);
  channels(2) = std::remainder(turn, 2.0 * std::numbers::pi) / dt_s * kDegPerRad;  // (4)
  channels(3) = u.dot(to_m);                                                       // (5)
  channels(4) = portable::asin(std::clamp(u.dot(to * root.forward_local), -1.0, 1.0)) * kDegPerRad;  // (6)
  channels(5) = portable::asin(std::clamp(u.dot(to * root.lateral_local), -1.0, 1.0)) * kDegPerRad;
}

Eigen::MatrixXd body_root_poses(const Skeleton& skeleton, const Eigen::MatrixXd& frames) {
  const RootPath path = root_path(skeleton, body_root_joint(skeleton), frames);
  Eigen::MatrixXd out(frames.rows(), 12);
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    const auto i = static_cast<size_t>(t);
    out.row(t).head<3>() = path.position_m[i].transpose();
    out.row(t).tail<9>() = Eigen::Map<const Eigen::Matrix<double, 1, 9>>(path.orientation[i].data());
  }
  return out;
}

RootPose root_pose_row(const Eigen::MatrixXd& poses, Eigen::Index t) {
  RootPose pose;
  pose.position_m = poses.row(t).head<3>().transpose();
  const Eigen::Matrix3d m = Eigen::Map<const Eigen::Matrix3d>(Eigen::Matrix<double, 9, 1>(poses.row(t).tail<9>()).data());
  pose.orientation = Eigen::Quaterniond(m).normalized().toRotationMatrix();
  return pose;
}

Eigen::MatrixXd root_motion(const Skeleton& skeleton, const RootFrame& root, const Eigen::MatrixXd& frames,
                            double rate_hz) {
  if (frames.rows() < 2) throw Error(fmt::format("root motion: {} frame(s); at least 2 are needed", frames.rows()));
  const RootPath path = root_path(skeleton, root.joint, frames);
  const auto T = frames.rows();
  Eigen::MatrixXd out(T, 1 + kRootMotionChannels);
  Eigen::VectorXd step(kRootMotionChannels);
  for (Eigen::Index t = 0; t < T; ++t) {
    const auto i = static_cast<size_t>(t);
    out(t, 0) = root_heading_rad(root, path.orientation[i]);
    const size_t from = t == 0 ? 0 : i - 1;
    root_motion_step(root, path.position_m[from], path.orientation[from], path.position_m[i], path.orientation[i],
                     1.0 / rate_hz, step);
    out.row(t).tail(kRootMotionChannels) = step.transpose();
  }
  out.block(0, 1, 1, 3) = out.block(1, 1, 1, 3);  // frame 0 has no step before it: frame 1's
  return out;
}

}  // namespace phasecast
