#include "phasecast/body_forecast.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "phasecast/error.h"
#include "phasecast/root_motion.h"

namespace phasecast {

void BodyForecast::resize(int joints, int steps) {
  if (position_m.rows() == 3 * joints && position_m.cols() == steps) return;
  position_m.resize(3 * joints, steps);
  position_sd_m.resize(3 * joints, steps);
}

namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
// The root forecast's tilt is the model's cycle plus the person's offset; a person walking
// or running leans far less than this, and root_orientation needs |sin roll| <= cos pitch.
constexpr double kMaxTiltDeg = 45.0;
constexpr int kPitch = 4, kRoll = 5;  // root_motion_channels() order

/// The skeleton the angles are placed on: the model's, or `given` with the model's
/// reference rotations on the joints of the same name (the angles are measured from them,
/// reference_angles.h).
std::shared_ptr<const Skeleton> skeleton_of(const Model& model, std::shared_ptr<const Skeleton> given) {
  if (const std::string why = BodyForecaster::unavailable_because(model); !why.empty())
    throw Error("BodyForecaster: " + why);
  if (!given || given == model.skeleton) return model.skeleton;
  auto own = std::make_shared<Skeleton>(*given);
  for (SkeletonJoint& joint : own->joints)
    if (const int j = model.skeleton->find_joint(joint.name); j >= 0)
      joint.reference_rotation = model.skeleton->joints[static_cast<size_t>(j)].reference_rotation;
  return own;
}

/// Whether model channel `name` belongs to the root chain of the model's skeleton.
bool in_model_root_chain(const Model& model, const std::string& name) {
  const int c = model.skeleton->find_channel(name);
  return c >= 0 && model.skeleton->channels[static_cast<size_t>(c)].joint <= model.root_motion->frame.joint;
}

}  // namespace

std::string BodyForecaster::unavailable_because(const Model& model) {
  if (!model.skeleton) return "the model has no skeleton (it was trained on clips without one)";
  if (!model.root_motion) return "the model has no root motion (retrain it from trials whose root travels)";
  return "";
}

BodyForecaster::BodyForecaster(const Model& model, std::shared_ptr<const Skeleton> skeleton)
    : skeleton_(skeleton_of(model, std::move(skeleton))), frame_(model.root_motion->frame) {
  const Skeleton& s = *skeleton_;
  frame_.joint = body_root_joint(s);
  first_ = frame_.joint;
  end_ = s.joints[static_cast<size_t>(first_)].subtree_end;
  for (int j = first_; j < end_; ++j) names_.push_back(s.joints[static_cast<size_t>(j)].name);
  for (const std::string& name : model.channels) {
    const int c = s.find_channel(name);
    if (c < 0 && !in_model_root_chain(model, name))
      throw Error(fmt::format("BodyForecaster: skeleton {} has no channel '{}' of the model", s.name, name));
    channel_of_.push_back(c >= 0 && s.channels[static_cast<size_t>(c)].joint > frame_.joint ? c : -1);
  }
  values_ = s.rest_values;
  pose_.resize(s);
  var_.resize(3, joints());
}

template <typename Angles>
void BodyForecaster::pose_at(const Angles& angles_deg, const Eigen::Matrix3d& orientation, Eigen::Matrix3d& rotate) {
  for (size_t d = 0; d < channel_of_.size(); ++d) {
    const int c = channel_of_[d];
    if (c < 0) continue;
    const double v = static_cast<double>(angles_deg(static_cast<Eigen::Index>(d)));
    values_(c) = std::isfinite(v) ? v : skeleton_->rest_values(c);
  }
  forward_kinematics(*skeleton_, values_, pose_);
  rotate = orientation * pose_.orientations[static_cast<size_t>(first_)].transpose();
}

void BodyForecaster::place(const Eigen::Ref<const Eigen::VectorXd>& angles_deg, const RootPose& pose,
                           Eigen::Matrix3Xd& out_m) {
  if (angles_deg.size() != static_cast<Eigen::Index>(channel_of_.size()))
    throw Error(fmt::format("BodyForecaster::place: {} angles, the model has {}", angles_deg.size(), channel_of_.size()));
  Eigen::Matrix3d rotate;
  pose_at(angles_deg, pose.orientation, rotate);
  out_m.resize(3, joints());
  const Eigen::Vector3d x0 = pose_.positions_m.col(first_);
  for (int j = first_; j < end_; ++j)
    out_m.col(j - first_) = pose.position_m + rotate * (pose_.positions_m.col(j) - x0);  // (1), (3)
}

void BodyForecaster::angle_variance(const float* sd_deg, const Eigen::Matrix3d& rotate, Eigen::Matrix3Xd& var) const {
  var.setZero();
  const Skeleton& s = *skeleton_;
  for (size_t d = 0; d < channel_of_.size(); ++d) {
    const int c = channel_of_[d];
    if (c < 0 || sd_deg[d] == 0.0f) continue;
    const SkeletonChannel& channel = s.channels[static_cast<size_t>(c)];
    const int q = channel.joint, below = s.joints[static_cast<size_t>(q)].subtree_end;
    const Eigen::Vector3d axis = rotate * pose_.channel_axes_world.col(c);  // M a_c: in the world frame
    if (!channel.rotation) {  // a translation moves q and everything below it along its axis
      const Eigen::Vector3d g2 = (axis * sd_deg[d]).array().square();
      for (int j = q; j < below; ++j) var.col(j - first_) += g2;
      continue;
    }
    const double scale = kRadPerDeg * sd_deg[d];
    const Eigen::Vector3d pivot = pose_.positions_m.col(q);
    for (int j = q + 1; j < below; ++j) {  // M (a_c x (x_j - x_q)) = (M a_c) x M (x_j - x_q)
      const Eigen::Vector3d arm = rotate * (pose_.positions_m.col(j) - pivot);
      var.col(j - first_) += (scale * axis.cross(arm)).array().square().matrix();
    }
  }
}

void BodyForecaster::forecast(const Forecast& angles, const RootForecast& root, BodyForecast& out) {
  const auto N = angles.mean.cols();
  if (root.heading_rad.size() != N || angles.mean.rows() != static_cast<Eigen::Index>(channel_of_.size()))
    throw Error(fmt::format("BodyForecaster::forecast: {} x {} angles and {} root steps, expected {} x N and N",
                            angles.mean.rows(), N, root.heading_rad.size(), channel_of_.size()));
  out.resize(joints(), static_cast<int>(N));
  const int up = static_cast<int>(frame_.up);
  const Eigen::Vector3d u = Eigen::Vector3d::Unit(up);
  for (Eigen::Index k = 0; k < N; ++k) {
    const double pitch = std::clamp(root.channels(kPitch, k), -kMaxTiltDeg, kMaxTiltDeg);
    const double roll = std::clamp(root.channels(kRoll, k), -kMaxTiltDeg, kMaxTiltDeg);
    const Eigen::Matrix3d W = root_orientation(frame_, root.heading_rad(k), pitch, roll);  // (2)
    Eigen::Matrix3d rotate;
    pose_at(angles.mean.col(k), W, rotate);
    angle_variance(angles.std.col(k).data(), rotate, var_);
    const Eigen::Vector3d X = root.position_m.col(k), x0 = pose_.positions_m.col(first_);
    Eigen::Vector3d root_var = Eigen::Vector3d::Constant(root.position_sd_m(k) * root.position_sd_m(k));
    root_var(up) = root.height_sd_m(k) * root.height_sd_m(k);
    const double sd_psi = root.heading_sd_rad(k);
    for (int p = 0; p < joints(); ++p) {
      const Eigen::Vector3d arm = rotate * (pose_.positions_m.col(first_ + p) - x0);
      const Eigen::Vector3d var = var_.col(p) + root_var + (sd_psi * u.cross(arm)).array().square().matrix();  // (4)
      out.position_m.block<3, 1>(3 * p, k) = (X + arm).cast<float>();                                        // (3)
      out.position_sd_m.block<3, 1>(3 * p, k) = var.cwiseSqrt().cast<float>();
    }
  }
}

}  // namespace phasecast
