/// @file
/// Where the body will be (beyond the paper): every joint's position in metres over the
/// forecast's horizon, with its std, from the forecast's angles (forecaster.h) and the
/// root's trajectory (root_tracker.h), by forward kinematics of a skeleton (skeleton.h).
///
/// At step k, with v_k the forecast's angles in the skeleton's channels (the skeleton's
/// rest values for a channel the model does not have; the body root's own rotation is the
/// root forecast's):
///
///   (1) root pose   W_k = root_orientation(psi_k, pitch_k, roll_k) (root_motion.h) of the
///                   root forecast's heading and tilt, X_k its position
///   (2) kinematics  r_0 = 0, F_0 = W_k; down the tree, joint p below parent q:
///                     r_p = r_q + F_q B_q t_p                        (t_p its offset)
///                     F_p = F_q B_q A_p R_1(v) R_2(v) ..             (A_p = Q_p C_p, B_p = C_p^T)
///                   so that joint p's world rotation is F_p B_p, and a_c = F.col(axis) as
///                   rotation c turns is its world axis, at pivot r_p
///   (3) position    x_pk = X_k + r_p
///   (4) std, per world axis i:
///                   var x_pk,i = sum_c sd_c^2 ((a_c x (r_p - r_c))_i)^2   rotations above p, the
///                                                                      FK Jacobian's columns
///                              + sum_t sd_t^2 (F_q B_q e_t)_i^2       translation channels above
///                              + sd_X^2 (floor axes), sd_h^2 (up)     the root's position
///                              + sd_psi^2 ((u x r_p)_i)^2             the heading, about the root
///                   with the errors independent of each other. With b, c the other two axes,
///                   (a x (r - o))_i = a_b r_c - a_c r_b - (a x o)_i is linear in (r_b, r_c, 1),
///                   so each term is a quadratic form in r_p whose 3 x 3 moments a joint
///                   inherits from its parent and passes on with its own rotations added:
///                   O(joints + rotations) per step instead of O(joints x depth). The heading
///                   is the rotation about u at r = 0; the root's position is a constant.
///
/// The joints are the body root and its subtree, in skeleton order: the chain above the
/// body root (Bandai's joint_Root) only carries it. (2) runs in single precision on
/// positions relative to the root (1e-7 of the body's size), on kLanes steps at once, one
/// per SIMD lane. The same (2) and (3) place a recorded frame at its recorded root pose
/// (place()), so that a forecast and the truth it is scored against come from one forward
/// kinematics.
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "phasecast/estimator/forecaster.h"
#include "phasecast/estimator/root_tracker.h"
#include "phasecast/model.h"
#include "phasecast/skeleton.h"

namespace phasecast {

/// Joint positions over N steps; column k - 1 is step k, so that the column-major storage
/// is step-major as on the wire. Single precision, as sent.
struct BodyForecast {
  Eigen::MatrixXf position_m;     ///< 3 P x N: joint p's x, y, z in rows 3p .. 3p + 2 (world frame, m)
  Eigen::MatrixXf position_sd_m;  ///< 3 P x N: their std along each world axis (m)
  Eigen::Matrix3Xf now_m;         ///< 3 x P: every joint at the frame's own time, when asked (NowFrame)
  void resize(int joints, int steps);
};

/// The frame itself, placed beside the forecast: every joint at the frame's own time.
struct NowFrame {
  Eigen::VectorXf angles_deg;  ///< D, the model's channels (NaN takes the rest value)
  RootPose pose;               ///< the body root's: the frame's own, or BodyForecaster::pose_now
};

class BodyForecaster {
 public:
  static constexpr int kLanes = 8;  ///< steps placed at once, one per SIMD lane (one AVX register, two SSE)
  using Lanes = Eigen::Array<float, kLanes, 1>;
  using LaneBlock = Eigen::Array<float, kLanes, Eigen::Dynamic>;  ///< a column per quantity, a row per lane

  /// Why `model` cannot give positions ("" when it can): no skeleton, no root motion.
  static std::string unavailable_because(const Model& model);

  /// On `skeleton` (null: the model's own). Preconditions: unavailable_because(model) is "",
  /// and the skeleton has every model channel that is not in its root chain (throws Error
  /// naming the first one missing).
  explicit BodyForecaster(const Model& model, std::shared_ptr<const Skeleton> skeleton = nullptr);

  int joints() const { return static_cast<int>(names_.size()); }  ///< P
  const std::vector<std::string>& joint_names() const { return names_; }
  /// Each joint's parent among joint_names() (-1 for the first, the body root): the bones to draw.
  std::vector<int> joint_parents() const;
  /// The joints that are points of their own (not repeats_a_point, skeleton.h), indices
  /// into joint_names() in order: 31 of the CMU skeleton's 38 joints. An MPJPE counts each
  /// point once (docs/algorithm.md section 12).
  const std::vector<int>& distinct_joints() const { return distinct_; }
  const Skeleton& skeleton() const { return *skeleton_; }
  const RootFrame& root_frame() const { return frame_; }  ///< the model's axes on this skeleton's body root

  /// (1)-(4) at every step of `angles` (D x N) along `root` (N steps), into `out` (resized
  /// only when P or N differ), and with `now` that frame into out.now_m: in a lane the
  /// steps leave free (N not a multiple of kLanes), else on its own. Preconditions: the
  /// same N in both, D angles in `now` (throws Error otherwise).
  void forecast(const Forecast& angles, const RootForecast& root, BodyForecast& out, const NowFrame* now = nullptr);
  /// The body root at `root`'s step 0 through (1): for a frame that sent no pose.
  RootPose pose_now(const RootForecast& root) const;

  /// (1) and (3) for one frame of the model's angles (D, degrees; NaN takes the rest value)
  /// with the body root at `pose`: 3 x P positions (m) into `out_m`.
  void place(const Eigen::Ref<const Eigen::VectorXd>& angles_deg, const RootPose& pose, Eigen::Matrix3Xd& out_m);

 private:
  /// The body root's subtree as (2) needs it, compiled once (skeleton.h).
  struct ChainJoint {
    int parent = -1;                                        // in the chain; -1 for the body root
    Eigen::Matrix3f to_axes = Eigen::Matrix3f::Identity();  // B_q A_p
    Eigen::Matrix3f parent_post = Eigen::Matrix3f::Identity();  // B_q
    Eigen::Vector3f offset_m = Eigen::Vector3f::Zero();     // B_q t_p at rest
    std::array<int, 3> translation{-1, -1, -1};             // model channel of t_p's x, y, z, or -1
    Eigen::Vector3f rest_m = Eigen::Vector3f::Zero();       // t_p at rest, for a translation channel
    int first_rotation = 0, rotations = 0;                  // into rotations_
    bool leaf = false;                                      // no joint below: F_p is not needed
  };
  struct ChainRotation {
    Axis axis = Axis::x;
    int joint = 0;     // in the chain
    int channel = -1;  // model channel, or -1: at rest
    float rest_rad = 0.0f;
  };
  void compile(const Model& model);
  /// Copies `n` (1 .. kLanes) steps' angles and std (D x n, degrees) into the lanes, the
  /// last repeated into the lanes beyond n.
  void load_lanes(const Eigen::Ref<const Eigen::MatrixXf>& angles_deg, const Eigen::Ref<const Eigen::MatrixXf>& sd_deg);
  /// (2) on the lanes, the body root at orientation W (lane l's in W_lanes_): every joint's
  /// r_p into r_m_, every rotation's world axis into axis_.
  void place_lanes();
  /// Lane l holds `now` (its angles, no std, its pose): a lane the steps leave free.
  void load_now(Eigen::Index l, const NowFrame& now);
  /// (4) on the lanes (place_lanes() first), the root's std per lane in root_sd_: var_.
  void variance_lanes();
  /// One lane per rotation's angle (radians): the model's, or the rest value where the
  /// model has none or sent a non-finite one.
  Lanes angle_rad(const ChainRotation& rotation) const;

  std::shared_ptr<const Skeleton> skeleton_;
  RootFrame frame_;                 // the model's axes on this skeleton's body root
  std::vector<std::string> names_;  // P
  std::vector<int> distinct_;       // distinct_joints()
  int channels_ = 0;                // D
  std::vector<ChainJoint> chain_;   // P
  std::vector<ChainRotation> rotations_;
  float length_unit_m_ = 1.0f;
  // Work space (no allocation per forecast), a row per lane.
  LaneBlock angle_deg_, sd_deg_;   // D each
  LaneBlock W_lanes_;              // 9: the body root's world rotation, column-major
  LaneBlock X_lanes_;              // 3: the body root's world position (m)
  LaneBlock root_sd_;              // 3: sd_X, sd_h, sd_psi
  Eigen::VectorXd now_deg_;        // D: forecast()'s frame, when no lane is free for it
  Eigen::Matrix3Xd now_placed_m_;  // 3 x P: and where place() put it
  LaneBlock frame_m_;              // 9 P: F_p, column-major
  LaneBlock r_m_;                  // 3 P: r_p
  LaneBlock axis_;                 // 3 per rotation: a_c
  LaneBlock moment_;               // 18 P: per axis i, the moments of (r_b, r_c, 1) below joint p
  LaneBlock var_;                  // 3 P
};

}  // namespace phasecast
