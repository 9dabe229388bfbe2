/// @file
/// Where the body will be (beyond the paper): every joint's position in metres over the
/// forecast's horizon, with its std, from the forecast's angles (forecaster.h) and the
/// root's trajectory (root_tracker.h), by forward kinematics of a skeleton (skeleton.h).
///
/// At step k, with v_k the forecast's angles in the skeleton's channels (the skeleton's
/// rest values for a channel the model does not have, and the root chain at rest):
///
///   (1) body frame  r_j = W_0^T (x_j(v_k) - x_0(v_k)): joint j in the body root's own
///                   frame, x_0 and W_0 the body root's position and orientation in that pose
///   (2) root pose   W_k = root_orientation(psi_k, pitch_k, roll_k) (root_motion.h) of the
///                   root forecast's heading and tilt, X_k its position
///   (3) position    x_jk = X_k + W_k r_j
///   (4) std, per world axis a:
///                   var x_jk,a = sum_c (M_k dr_j/dv_c)_a^2 sd_c^2    the angles, through the
///                                                                   FK Jacobian, M_k = W_k W_0^T
///                              + sd_X^2 (floor axes), sd_h^2 (up)    the root's position
///                              + (sd_psi (u x (x_jk - X_k))_a)^2     the heading, about the root
///                   with the channels' errors independent of each other.
///
/// The joints are the body root and its subtree, in skeleton order: the chain above the
/// body root (Bandai's joint_Root) only carries it. The same (1) and (3) place a recorded
/// frame at its recorded root pose (place()), so that a forecast and the truth it is
/// scored against come from one forward kinematics.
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
  void resize(int joints, int steps);
};

class BodyForecaster {
 public:
  /// Why `model` cannot give positions ("" when it can): no skeleton, no root motion.
  static std::string unavailable_because(const Model& model);

  /// On `skeleton` (null: the model's own). Preconditions: unavailable_because(model) is "",
  /// and the skeleton has every model channel that is not in its root chain (throws Error
  /// naming the first one missing).
  explicit BodyForecaster(const Model& model, std::shared_ptr<const Skeleton> skeleton = nullptr);

  int joints() const { return static_cast<int>(names_.size()); }  ///< P
  const std::vector<std::string>& joint_names() const { return names_; }
  const Skeleton& skeleton() const { return *skeleton_; }
  const RootFrame& root_frame() const { return frame_; }  ///< the model's axes on this skeleton's body root

  /// (1)-(4) at every step of `angles` (D x N) along `root` (N steps), into `out` (resized
  /// only when P or N differ). Precondition: the same N in both (throws Error otherwise).
  void forecast(const Forecast& angles, const RootForecast& root, BodyForecast& out);

  /// (1) and (3) for one frame of the model's angles (D, degrees; NaN takes the rest value)
  /// with the body root at `pose`: 3 x P positions (m) into `out_m`.
  void place(const Eigen::Ref<const Eigen::VectorXd>& angles_deg, const RootPose& pose, Eigen::Matrix3Xd& out_m);

 private:
  /// The body root's subtree as forward kinematics needs it, compiled once (skeleton.h):
  /// joint p's world rotation is W_parent A_p R_1 R_2 .. B_p, A_p = Q_p C_p, B_p = C_p^T.
  struct ChainJoint {
    int parent = -1;  // in the chain; -1 for the body root
    Eigen::Matrix3d pre = Eigen::Matrix3d::Identity(), post = Eigen::Matrix3d::Identity();
    Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();  // t_p at rest
    std::array<int, 3> translation{-1, -1, -1};          // model channel of tx, ty, tz, or -1
    int first_rotation = 0, rotations = 0;               // into rotations_
    int subtree_end = 0;                                 // in the chain
  };
  struct ChainRotation {
    Axis axis = Axis::x;
    int joint = 0;         // in the chain
    int channel = -1;      // model channel, or -1: at rest
    double rest_deg = 0.0;
  };
  void compile(const Model& model);
  /// (1)-(3) for one frame: the model's angles (`angles_deg(d)`, NaN: rest) with the body
  /// root at (X, W): every joint's world position into x_m_, every rotation's world axis
  /// into axis_.
  template <typename Angles>
  void place_frame(const Angles& angles_deg, const Eigen::Vector3d& X, const Eigen::Matrix3d& W);
  /// (4)'s first term for the frame place_frame placed: the angles' variance along each
  /// world axis into var_.
  void angle_variance(const float* sd_deg);

  std::shared_ptr<const Skeleton> skeleton_;
  RootFrame frame_;                 // the model's axes on this skeleton's body root
  std::vector<std::string> names_;  // P
  int channels_ = 0;                // D
  std::vector<ChainJoint> chain_;   // P
  std::vector<ChainRotation> rotations_;
  double length_unit_m_ = 1.0;
  // Work space (no allocation per forecast).
  Eigen::ArrayXf angle_rad_, sin_, cos_;  // per rotation
  Eigen::Matrix3Xd x_m_, axis_;           // 3 x P positions; 3 x rotations world axes
  std::vector<Eigen::Matrix3d> rotation_; // P world rotations
  Eigen::Matrix3Xd var_;                  // 3 x P
};

}  // namespace phasecast
