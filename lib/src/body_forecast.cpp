#include "phasecast/body_forecast.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "phasecast/root_motion.h"

namespace phasecast {

void BodyForecast::resize(int joints, int steps) {
  if (position_m.rows() == 3 * joints && position_m.cols() == steps) return;
  position_m.resize(3 * joints, steps);
  position_sd_m.resize(3 * joints, steps);
}

namespace {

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
  for (int j = frame_.joint; j < s.joints[static_cast<size_t>(frame_.joint)].subtree_end; ++j)
    names_.push_back(s.joints[static_cast<size_t>(j)].name);
  compile(model);
  const auto R = static_cast<Eigen::Index>(rotations_.size());
  angle_rad_.resize(R);
  sin_.resize(R);
  cos_.resize(R);
  axis_.resize(3, R);
  x_m_.resize(3, joints());
  rotation_.assign(static_cast<size_t>(joints()), Eigen::Matrix3d::Identity());
  var_.resize(3, joints());
}

void BodyForecaster::compile(const Model& model) {
  const Skeleton& s = *skeleton_;
  const int first = frame_.joint;
  channels_ = model.channel_count();
  length_unit_m_ = s.length_unit_m;
  std::vector<int> layout(static_cast<size_t>(s.channel_count()), -1);  // skeleton channel -> model channel
  for (int d = 0; d < channels_; ++d) {
    const std::string& name = model.channels[static_cast<size_t>(d)];
    const int c = s.find_channel(name);
    if (c < 0 && !in_model_root_chain(model, name))
      throw Error(fmt::format("BodyForecaster: skeleton {} has no channel '{}' of the model", s.name, name));
    if (c >= 0 && s.channels[static_cast<size_t>(c)].joint > first) layout[static_cast<size_t>(c)] = d;
  }
  for (int j = first; j < first + joints(); ++j) {
    const SkeletonJoint& joint = s.joints[static_cast<size_t>(j)];
    ChainJoint link;
    link.parent = j == first ? -1 : joint.parent - first;
    link.pre = joint.reference_rotation * joint.pre_rotation;
    link.post = joint.pre_rotation.transpose();
    link.offset_m = joint.offset_m;
    link.subtree_end = joint.subtree_end - first;
    for (int k = 0; k < 3; ++k)
      if (const int c = joint.translation_channel[static_cast<size_t>(k)]; c >= 0) {
        link.offset_m(k) = s.rest_values(c) * s.length_unit_m;
        link.translation[static_cast<size_t>(k)] = layout[static_cast<size_t>(c)];
      }
    link.first_rotation = static_cast<int>(rotations_.size());
    if (j > first)  // the body root's own rotation is the root forecast's
      for (const int c : joint.rotation_channels)
        rotations_.push_back({s.channels[static_cast<size_t>(c)].axis, j - first, layout[static_cast<size_t>(c)],
                              s.rest_values(c)});
    link.rotations = static_cast<int>(rotations_.size()) - link.first_rotation;
    chain_.push_back(link);
  }
}

template <typename Angles>
void BodyForecaster::place_frame(const Angles& angles_deg, const Eigen::Vector3d& X, const Eigen::Matrix3d& W) {
  // Every rotation's sine and cosine at once (vectorised, single precision: 1e-7 of a
  // bone's length).
  for (size_t r = 0; r < rotations_.size(); ++r) {
    const ChainRotation& rot = rotations_[r];
    const double v = rot.channel >= 0 ? static_cast<double>(angles_deg(rot.channel)) : rot.rest_deg;
    angle_rad_(static_cast<Eigen::Index>(r)) = static_cast<float>((std::isfinite(v) ? v : rot.rest_deg) * kRadPerDeg);
  }
  sin_ = angle_rad_.sin();
  cos_ = angle_rad_.cos();
  x_m_.col(0) = X;
  rotation_[0] = W;
  for (size_t p = 1; p < chain_.size(); ++p) {
    const ChainJoint& link = chain_[p];
    const Eigen::Matrix3d& parent = rotation_[static_cast<size_t>(link.parent)];
    Eigen::Vector3d t = link.offset_m;
    for (int k = 0; k < 3; ++k)
      if (const int d = link.translation[static_cast<size_t>(k)]; d >= 0 && std::isfinite(static_cast<double>(angles_deg(d))))
        t(k) = static_cast<double>(angles_deg(d)) * length_unit_m_;
    x_m_.col(static_cast<Eigen::Index>(p)) = x_m_.col(link.parent) + parent * t;
    Eigen::Matrix3d R = parent * link.pre;
    for (int r = link.first_rotation; r < link.first_rotation + link.rotations; ++r) {
      // R <- R R_axis(v): the other two columns turn by v about the axis column.
      const int i = static_cast<int>(rotations_[static_cast<size_t>(r)].axis), a = (i + 1) % 3, b = (i + 2) % 3;
      axis_.col(r) = R.col(i);
      const double sv = sin_(r), cv = cos_(r);
      const Eigen::Vector3d ca = R.col(a), cb = R.col(b);
      R.col(a) = cv * ca + sv * cb;
      R.col(b) = cv * cb - sv * ca;
    }
    rotation_[p] = R * link.post;
  }
}

void BodyForecaster::place(const Eigen::Ref<const Eigen::VectorXd>& angles_deg, const RootPose& pose,
                           Eigen::Matrix3Xd& out_m) {
  if (angles_deg.size() != channels_)
    throw Error(fmt::format("BodyForecaster::place: {} angles, the model has {}", angles_deg.size(), channels_));
  place_frame(angles_deg, pose.position_m, pose.orientation);  // (1), (3)
  out_m = x_m_;
}

void BodyForecaster::angle_variance(const float* sd_deg) {
  var_.setZero();
  for (size_t r = 0; r < rotations_.size(); ++r) {
    const ChainRotation& rot = rotations_[r];
    if (rot.channel < 0 || sd_deg[rot.channel] == 0.0f) continue;
    const double scale = kRadPerDeg * sd_deg[rot.channel];
    const Eigen::Vector3d axis = scale * axis_.col(static_cast<Eigen::Index>(r)), pivot = x_m_.col(rot.joint);
    for (int j = rot.joint + 1; j < chain_[static_cast<size_t>(rot.joint)].subtree_end; ++j)  // a x (x_j - x_q)
      var_.col(j) += axis.cross(Eigen::Vector3d(x_m_.col(j) - pivot)).array().square().matrix();
  }
  for (const ChainJoint& link : chain_)  // a translation moves its joint and everything below it
    for (int k = 0; k < 3; ++k)
      if (const int d = link.translation[static_cast<size_t>(k)]; d >= 0 && sd_deg[d] > 0.0f) {
        const auto p = static_cast<int>(&link - chain_.data());
        const Eigen::Vector3d g = rotation_[static_cast<size_t>(std::max(link.parent, 0))].col(k) * length_unit_m_ * sd_deg[d];
        for (int j = p; j < link.subtree_end; ++j) var_.col(j) += g.array().square().matrix();
      }
}

void BodyForecaster::forecast(const Forecast& angles, const RootForecast& root, BodyForecast& out) {
  const auto N = angles.mean.cols();
  if (root.heading_rad.size() != N || angles.mean.rows() != channels_)
    throw Error(fmt::format("BodyForecaster::forecast: {} x {} angles and {} root steps, expected {} x N and N",
                            angles.mean.rows(), N, root.heading_rad.size(), channels_));
  out.resize(joints(), static_cast<int>(N));
  const int up = static_cast<int>(frame_.up);
  const Eigen::Vector3d u = Eigen::Vector3d::Unit(up);
  for (Eigen::Index k = 0; k < N; ++k) {
    const double pitch = std::clamp(root.channels(kPitch, k), -kMaxTiltDeg, kMaxTiltDeg);
    const double roll = std::clamp(root.channels(kRoll, k), -kMaxTiltDeg, kMaxTiltDeg);
    const Eigen::Vector3d X = root.position_m.col(k);
    place_frame(angles.mean.col(k), X, root_orientation(frame_, root.heading_rad(k), pitch, roll));  // (2), (3)
    angle_variance(angles.std.col(k).data());
    Eigen::Vector3d root_var = Eigen::Vector3d::Constant(root.position_sd_m(k) * root.position_sd_m(k));
    root_var(up) = root.height_sd_m(k) * root.height_sd_m(k);
    const double sd_psi = root.heading_sd_rad(k);
    for (int p = 0; p < joints(); ++p) {
      const Eigen::Vector3d arm = x_m_.col(p) - X;
      const Eigen::Vector3d var = var_.col(p) + root_var + (sd_psi * u.cross(arm)).array().square().matrix();  // (4)
      out.position_m.block<3, 1>(3 * p, k) = x_m_.col(p).cast<float>();
      out.position_sd_m.block<3, 1>(3 * p, k) = var.cwiseSqrt().cast<float>();
    }
  }
}

}  // namespace phasecast
