#include "phasecast/body_forecast.h"

#if defined(__SSE2__)
#include <immintrin.h>
#include <sleef.h>
#endif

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
constexpr double kMaxAxisChangeDeg = 0.5;  // between a joint's axes on two skeletons of one convention
constexpr int kMoments = 6;            // per world axis, (4)'s 3 x 3 symmetric moments

/// The skeleton the angles are placed on: the model's, or `given` with the model's
/// reference rotations on the joints of the same name (the angles are measured from them,
/// reference_angles.h).
std::shared_ptr<const Skeleton> skeleton_of(const Model& model, std::shared_ptr<const Skeleton> given) {
  if (const std::string why = BodyForecaster::unavailable_because(model); !why.empty())
    throw Error("BodyForecaster: " + why);
  if (!given || given == model.skeleton) return model.skeleton;
  auto own = std::make_shared<Skeleton>(*given);
  for (SkeletonJoint& joint : own->joints) {
    const int j = model.skeleton->find_joint(joint.name);
    if (j < 0) continue;
    const SkeletonJoint& model_joint = model.skeleton->joints[static_cast<size_t>(j)];
    // The angles are about the model's joint axes: a skeleton whose axes differ (another
    // capture system's convention) would bend every joint the wrong way.
    const double apart_deg = Eigen::AngleAxisd(model_joint.pre_rotation.transpose() * joint.pre_rotation).angle() * kDegPerRad;
    if (apart_deg > kMaxAxisChangeDeg)
      throw Error(fmt::format("BodyForecaster: joint {}'s axes on skeleton {} are {:.3g} deg from the model's (at most {}): "
                              "a skeleton must be of the model's convention, only its bones its own",
                              joint.name, own->name, apart_deg, kMaxAxisChangeDeg));
    joint.reference_rotation = model_joint.reference_rotation;
  }
  return own;
}

/// Whether model channel `name` belongs to the root chain of the model's skeleton.
bool in_model_root_chain(const Model& model, const std::string& name) {
  const int c = model.skeleton->find_channel(name);
  return c >= 0 && model.skeleton->channels[static_cast<size_t>(c)].joint <= model.root_motion->frame.joint;
}

/// sin and cos of every lane: SLEEF's vector sincos (3.5 ULP, the CPU's best SSE / AVX2 build
/// picked at load time) where there are SSE registers, Eigen's packets elsewhere.
void sin_cos(const BodyForecaster::Lanes& v, BodyForecaster::Lanes& sin_v, BodyForecaster::Lanes& cos_v) {
#if defined(__SSE2__)
  static_assert(BodyForecaster::kLanes % 4 == 0);
  for (int l = 0; l < BodyForecaster::kLanes; l += 4) {
    const Sleef___m128_2 sc = Sleef_sincosf4_u35(_mm_loadu_ps(v.data() + l));
    _mm_storeu_ps(sin_v.data() + l, sc.x);
    _mm_storeu_ps(cos_v.data() + l, sc.y);
  }
#else
  sin_v = v.sin();
  cos_v = v.cos();
#endif
}

/// dst = src^T for col-major src (rows x cols, leading dimension ld_src) into dst (cols x
/// rows, ld_dst): what turns a step per column into a step per lane and back. In 4 x 4
/// blocks of SSE registers where there are any, element by element at the edges.
void transpose_into(const float* src, Eigen::Index ld_src, Eigen::Index rows, Eigen::Index cols, float* dst,
                    Eigen::Index ld_dst) {
  Eigen::Index r = 0;
#if defined(__SSE2__)
  for (; r + 4 <= rows; r += 4) {
    Eigen::Index c = 0;
    for (; c + 4 <= cols; c += 4) {
      __m128 c0 = _mm_loadu_ps(src + (c + 0) * ld_src + r), c1 = _mm_loadu_ps(src + (c + 1) * ld_src + r);
      __m128 c2 = _mm_loadu_ps(src + (c + 2) * ld_src + r), c3 = _mm_loadu_ps(src + (c + 3) * ld_src + r);
      _MM_TRANSPOSE4_PS(c0, c1, c2, c3);
      _mm_storeu_ps(dst + (r + 0) * ld_dst + c, c0);
      _mm_storeu_ps(dst + (r + 1) * ld_dst + c, c1);
      _mm_storeu_ps(dst + (r + 2) * ld_dst + c, c2);
      _mm_storeu_ps(dst + (r + 3) * ld_dst + c, c3);
    }
    for (; c < cols; ++c)
      for (Eigen::Index i = r; i < r + 4; ++i) dst[i * ld_dst + c] = src[c * ld_src + i];
  }
#endif
  for (; r < rows; ++r)
    for (Eigen::Index c = 0; c < cols; ++c) dst[r * ld_dst + c] = src[c * ld_src + r];
}

/// (4)'s moments below a joint: per world axis i, the 3 x 3 quadratic form in (r_b, r_c, 1)
/// (b, c the axes after i) as bb, bc, cc, b1, c1, 11. Rotations at one pivot o with
/// Jacobian columns a_r x (r - o) add sum_r sd_r^2 ((a_r x (r - o))_i)^2
///   = A_bb d_c^2 - 2 A_bc d_b d_c + A_cc d_b^2,   d = r - o,  A = sum_r sd_r^2 a_r a_r^T,
/// so they are summed into A first: 6 products per rotation instead of 18.
struct AxisMoments {
  BodyForecaster::Lanes xx = BodyForecaster::Lanes::Zero(), xy = xx, xz = xx, yy = xx, yz = xx, zz = xx;  // A
  void add(const BodyForecaster::Lanes& ax, const BodyForecaster::Lanes& ay, const BodyForecaster::Lanes& az,
           const BodyForecaster::Lanes& sd) {
    const BodyForecaster::Lanes tx = ax * sd, ty = ay * sd, tz = az * sd;
    xx += tx * tx, xy += tx * ty, xz += tx * tz, yy += ty * ty, yz += ty * tz, zz += tz * tz;
  }
  const BodyForecaster::Lanes& at(int i, int j) const {
    if (i > j) std::swap(i, j);
    return i == 0 ? (j == 0 ? xx : j == 1 ? xy : xz) : i == 1 ? (j == 1 ? yy : yz) : zz;
  }
};

template <typename Block>
void add_pivot_moments(Block&& moment, const AxisMoments& A, const BodyForecaster::Lanes* pivot_m) {
  for (int i = 0; i < 3; ++i) {
    const int b = (i + 1) % 3, c = (i + 2) % 3;
    const BodyForecaster::Lanes &bb = A.at(c, c), &bc = A.at(b, c), &cc = A.at(b, b);  // of d_b^2, -d_b d_c, d_c^2
    const BodyForecaster::Lanes &ob = pivot_m[b], &oc = pivot_m[c];
    moment.col(6 * i + 0) += bb;
    moment.col(6 * i + 1) -= bc;
    moment.col(6 * i + 2) += cc;
    moment.col(6 * i + 3) += bc * oc - bb * ob;
    moment.col(6 * i + 4) += bc * ob - cc * oc;
    moment.col(6 * i + 5) += bb * ob * ob - 2.0f * bc * ob * oc + cc * oc * oc;
  }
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
  for (int j = frame_.joint; j < s.joints[static_cast<size_t>(frame_.joint)].subtree_end; ++j) {
    if (!repeats_a_point(s, j, frame_.joint)) distinct_.push_back(static_cast<int>(names_.size()));
    names_.push_back(s.joints[static_cast<size_t>(j)].name);
  }
  compile(model);
  const int P = joints();
  angle_deg_.resize(kLanes, channels_);
  sd_deg_.resize(kLanes, channels_);
  W_lanes_.resize(kLanes, 9);
  X_lanes_.resize(kLanes, 3);
  root_sd_.resize(kLanes, 3);
  frame_m_.resize(kLanes, 9 * P);
  r_m_.resize(kLanes, 3 * P);
  axis_.resize(kLanes, 3 * static_cast<Eigen::Index>(rotations_.size()));
  moment_.resize(kLanes, 3 * kMoments * P);
  var_.resize(kLanes, 3 * P);
}

std::vector<int> BodyForecaster::joint_parents() const {
  std::vector<int> parents;
  for (int p = 0; p < joints(); ++p)
    parents.push_back(p == 0 ? -1 : skeleton_->joints[static_cast<std::size_t>(frame_.joint + p)].parent - frame_.joint);
  return parents;
}

void BodyForecaster::compile(const Model& model) {
  const Skeleton& s = *skeleton_;
  const int first = frame_.joint;
  channels_ = model.channel_count();
  length_unit_m_ = static_cast<float>(s.length_unit_m);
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
    // F_0 is W itself: the body root's own B is the identity.
    const Eigen::Matrix3d B_parent = link.parent <= 0 ? Eigen::Matrix3d::Identity()
                                                      : Eigen::Matrix3d(s.joints[static_cast<size_t>(joint.parent)].pre_rotation.transpose());
    Eigen::Vector3d t_m = joint.offset_m;
    for (int k = 0; k < 3; ++k)
      if (const int c = joint.translation_channel[static_cast<size_t>(k)]; c >= 0) {
        t_m(k) = s.rest_values(c) * s.length_unit_m;
        link.translation[static_cast<size_t>(k)] = layout[static_cast<size_t>(c)];
      }
    link.to_axes = (B_parent * joint.reference_rotation * joint.pre_rotation).cast<float>();
    link.parent_post = B_parent.cast<float>();
    link.rest_m = t_m.cast<float>();
    link.offset_m = (B_parent * t_m).cast<float>();
    link.leaf = joint.subtree_end == j + 1;
    link.first_rotation = static_cast<int>(rotations_.size());
    if (j > first)  // the body root's own rotation is the root forecast's
      for (const int c : joint.rotation_channels)
        rotations_.push_back({s.channels[static_cast<size_t>(c)].axis, j - first, layout[static_cast<size_t>(c)],
                              static_cast<float>(s.rest_values(c) * kRadPerDeg)});
    link.rotations = static_cast<int>(rotations_.size()) - link.first_rotation;
    chain_.push_back(link);
  }
}

void BodyForecaster::load_lanes(const Eigen::Ref<const Eigen::MatrixXf>& angles_deg,
                                const Eigen::Ref<const Eigen::MatrixXf>& sd_deg) {
  const auto n = angles_deg.cols();
  transpose_into(angles_deg.data(), angles_deg.outerStride(), channels_, n, angle_deg_.data(), kLanes);
  transpose_into(sd_deg.data(), sd_deg.outerStride(), channels_, n, sd_deg_.data(), kLanes);
  for (Eigen::Index l = n; l < kLanes; ++l) {  // the last step again
    angle_deg_.row(l) = angle_deg_.row(n - 1);
    sd_deg_.row(l) = sd_deg_.row(n - 1);
  }
}

BodyForecaster::Lanes BodyForecaster::angle_rad(const ChainRotation& rotation) const {
  const Lanes rest = Lanes::Constant(rotation.rest_rad);
  if (rotation.channel < 0) return rest;
  const Lanes v = angle_deg_.col(rotation.channel) * static_cast<float>(kRadPerDeg);
  return v.isFinite().select(v, rest);
}

void BodyForecaster::place_lanes() {
  // (2), joint by joint in skeleton order (parents first); F(p, i, c) is F_p's row i, column c.
  auto F = [this](int p, int i, int c) { return frame_m_.col(9 * p + 3 * c + i); };
  auto r = [this](int p, int i) { return r_m_.col(3 * p + i); };
  frame_m_.leftCols(9) = W_lanes_;
  r_m_.leftCols(3).setZero();
  for (int p = 1; p < joints(); ++p) {
    const ChainJoint& link = chain_[static_cast<size_t>(p)];
    const int q = link.parent;
    Eigen::Array<float, kLanes, 3> Bt_m = link.offset_m.transpose().replicate(kLanes, 1).array();  // B_q t_p
    for (int k = 0; k < 3; ++k)
      if (const int d = link.translation[static_cast<size_t>(k)]; d >= 0) {
        const Lanes v = angle_deg_.col(d) * length_unit_m_;
        const Lanes change = v.isFinite().select(v - link.rest_m(k), Lanes::Zero());
        for (int i = 0; i < 3; ++i) Bt_m.col(i) += link.parent_post(i, k) * change;
      }
    for (int i = 0; i < 3; ++i)
      r(p, i) = r(q, i) + F(q, i, 0) * Bt_m.col(0) + F(q, i, 1) * Bt_m.col(1) + F(q, i, 2) * Bt_m.col(2);
    if (link.leaf) continue;
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < 3; ++i)
        F(p, i, c) = F(q, i, 0) * link.to_axes(0, c) + F(q, i, 1) * link.to_axes(1, c) + F(q, i, 2) * link.to_axes(2, c);
    for (int k = link.first_rotation; k < link.first_rotation + link.rotations; ++k) {
      // F <- F R_axis(v): the other two columns turn by v about the axis column.
      const ChainRotation& rotation = rotations_[static_cast<size_t>(k)];
      const int i = static_cast<int>(rotation.axis), a = (i + 1) % 3, b = (i + 2) % 3;
      Lanes sv, cv;
      sin_cos(angle_rad(rotation), sv, cv);
      for (int m = 0; m < 3; ++m) {
        axis_.col(3 * k + m) = F(p, m, i);
        const Lanes fa = F(p, m, a), fb = F(p, m, b);
        F(p, m, a) = cv * fa + sv * fb;
        F(p, m, b) = cv * fb - sv * fa;
      }
    }
  }
}

void BodyForecaster::variance_lanes() {
  const int up = static_cast<int>(frame_.up);
  auto moments = [this](int p) { return moment_.middleCols(3 * kMoments * p, 3 * kMoments); };
  auto r = [this](int p, int i) { return Lanes(r_m_.col(3 * p + i)); };
  // The body root's: its position as constants, the heading as the rotation about u at r = 0.
  moments(0).setZero();
  for (int i = 0; i < 3; ++i) moments(0).col(kMoments * i + 5) = (i == up ? root_sd_.col(1) : root_sd_.col(0)).square();
  AxisMoments heading;
  heading.add(Lanes::Constant(up == 0), Lanes::Constant(up == 1), Lanes::Constant(up == 2), root_sd_.col(2));
  const Lanes origin[3] = {Lanes::Zero(), Lanes::Zero(), Lanes::Zero()};
  add_pivot_moments(moments(0), heading, origin);
  for (int p = 0; p < joints(); ++p) {
    const ChainJoint& link = chain_[static_cast<size_t>(p)];
    if (p > 0) moments(p) = moments(link.parent);
    for (int k = 0; k < 3; ++k)  // a translation moves its joint and everything below it
      if (const int d = link.translation[static_cast<size_t>(k)]; d >= 0)
        for (int i = 0; i < 3; ++i) {
          const int q = link.parent;
          const Lanes dir = frame_m_.col(9 * q + i) * link.parent_post(0, k) + frame_m_.col(9 * q + 3 + i) * link.parent_post(1, k) +
                            frame_m_.col(9 * q + 6 + i) * link.parent_post(2, k);  // (F_q B_q e_k)_i
          moments(p).col(kMoments * i + 5) += (dir * length_unit_m_ * sd_deg_.col(d)).square();
        }
    const Lanes x[3] = {r(p, 0), r(p, 1), r(p, 2)};
    for (int i = 0; i < 3; ++i) {
      const int b = (i + 1) % 3, c = (i + 2) % 3;
      const auto m = moments(p).middleCols(kMoments * i, kMoments);
      var_.col(3 * p + i) = m.col(0) * x[b] * x[b] + 2.0f * m.col(1) * x[b] * x[c] + m.col(2) * x[c] * x[c] +
                            2.0f * (m.col(3) * x[b] + m.col(4) * x[c]) + m.col(5);
    }
    if (link.leaf || link.rotations == 0) continue;
    AxisMoments A;
    for (int k = link.first_rotation; k < link.first_rotation + link.rotations; ++k)
      if (const int channel = rotations_[static_cast<size_t>(k)].channel; channel >= 0)
        A.add(axis_.col(3 * k), axis_.col(3 * k + 1), axis_.col(3 * k + 2), sd_deg_.col(channel) * static_cast<float>(kRadPerDeg));
    add_pivot_moments(moments(p), A, x);
  }
}

void BodyForecaster::place(const Eigen::Ref<const Eigen::VectorXd>& angles_deg, const RootPose& pose,
                           Eigen::Matrix3Xd& out_m) {
  if (angles_deg.size() != channels_)
    throw Error(fmt::format("BodyForecaster::place: {} angles, the model has {}", angles_deg.size(), channels_));
  angle_deg_ = angles_deg.cast<float>().transpose().array().replicate(kLanes, 1);
  W_lanes_ = Eigen::Map<const Eigen::Matrix<double, 1, 9>>(pose.orientation.data()).cast<float>().array().replicate(kLanes, 1);
  place_lanes();  // (2)
  out_m.resize(3, joints());
  for (int p = 0; p < joints(); ++p)  // (3)
    for (int i = 0; i < 3; ++i) out_m(i, p) = pose.position_m(i) + static_cast<double>(r_m_(0, 3 * p + i));
}

RootPose BodyForecaster::pose_now(const RootForecast& root) const {
  const double pitch = std::clamp(root.now_channels(kPitch), -kMaxTiltDeg, kMaxTiltDeg);
  const double roll = std::clamp(root.now_channels(kRoll), -kMaxTiltDeg, kMaxTiltDeg);
  return {root.now_position_m, root_orientation(frame_, root.now_heading_rad, pitch, roll)};
}

void BodyForecaster::load_now(Eigen::Index l, const NowFrame& now) {
  angle_deg_.row(l) = now.angles_deg.transpose().array();
  sd_deg_.row(l).setZero();
  W_lanes_.row(l) = Eigen::Map<const Eigen::Matrix<double, 1, 9>>(now.pose.orientation.data()).cast<float>().array();
  X_lanes_.row(l) = now.pose.position_m.transpose().cast<float>().array();
  root_sd_.row(l).setZero();
}

void BodyForecaster::forecast(const Forecast& angles, const RootForecast& root, BodyForecast& out, const NowFrame* now) {
  const auto N = angles.mean.cols();
  if (root.heading_rad.size() != N || angles.mean.rows() != channels_)
    throw Error(fmt::format("BodyForecaster::forecast: {} x {} angles and {} root steps, expected {} x N and N",
                            angles.mean.rows(), N, root.heading_rad.size(), channels_));
  if (now && now->angles_deg.size() != channels_)
    throw Error(fmt::format("BodyForecaster::forecast: {} angles now, the model has {}", now->angles_deg.size(), channels_));
  out.resize(joints(), static_cast<int>(N));
  const bool spare = now && N % kLanes != 0;  // the last batch has a lane for the frame itself
  for (Eigen::Index k0 = 0; k0 < N; k0 += kLanes) {
    const Eigen::Index n = std::min<Eigen::Index>(kLanes, N - k0);
    const bool now_here = spare && k0 + kLanes >= N;  // in lane n
    load_lanes(angles.mean.middleCols(k0, n), angles.std.middleCols(k0, n));
    for (Eigen::Index l = 0; l < kLanes; ++l) {  // (1)
      const Eigen::Index k = k0 + std::min(l, n - 1);
      const double pitch = std::clamp(root.channels(kPitch, k), -kMaxTiltDeg, kMaxTiltDeg);
      const double roll = std::clamp(root.channels(kRoll, k), -kMaxTiltDeg, kMaxTiltDeg);
      const Eigen::Matrix3d W = root_orientation(frame_, root.heading_rad(k), pitch, roll);
      W_lanes_.row(l) = Eigen::Map<const Eigen::Matrix<double, 1, 9>>(W.data()).cast<float>().array();
      X_lanes_.row(l) = root.position_m.col(k).transpose().cast<float>().array();
      root_sd_.row(l) << static_cast<float>(root.position_sd_m(k)), static_cast<float>(root.height_sd_m(k)),
          static_cast<float>(root.heading_sd_rad(k));
    }
    if (now_here) load_now(n, *now);
    place_lanes();     // (2)
    variance_lanes();  // (4)
    for (int p = 0; p < joints(); ++p)  // (3), in place
      for (int i = 0; i < 3; ++i) r_m_.col(3 * p + i) += X_lanes_.col(i);
    var_ = var_.max(0.0f).sqrt();
    transpose_into(r_m_.data(), kLanes, n, r_m_.cols(), out.position_m.col(k0).data(), out.position_m.rows());
    transpose_into(var_.data(), kLanes, n, var_.cols(), out.position_sd_m.col(k0).data(), out.position_sd_m.rows());
    if (now_here) {
      out.now_m.resize(3, joints());
      for (int p = 0; p < joints(); ++p) out.now_m.col(p) = r_m_.row(n).segment<3>(3 * p).transpose().matrix();
    }
  }
  if (now && !spare) {  // every lane a step's: the frame on its own
    now_deg_ = now->angles_deg.cast<double>();
    place(now_deg_, now->pose, now_placed_m_);
    out.now_m = now_placed_m_.cast<float>();
  }
}

}  // namespace phasecast
