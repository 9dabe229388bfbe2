/// @file
/// Joint angles measured from a reference orientation of each joint, the convention of a
/// model trained on BVH (docs/algorithm.md, section 9).
///
/// Why: a BVH file's Euler angles are measured from its zero pose, which capture systems
/// choose freely. Bandai Namco's bones lie along their local X, so standing upright puts
/// the spine at Xrotation ~ 90 degrees, the gimbal lock of its Z X Y order: there a
/// small bend swings Zrotation and Yrotation by tens of degrees in opposite directions,
/// and they wrap at +-180. A model of such channels learns the parametrisation, not the
/// motion. Measured from the joint's mean orientation instead, the same motion is a few
/// small angles of the same axes and order:
///
///   file:      L_j = C_j R(v_file) C_j^T
///   reference: L_j = Q_j C_j R(v) C_j^T,  so  R(v) = (C_j^T Q_j^T C_j) R(v_file)
///
/// with Q_j the chordal mean of L_j over a take (the rotation nearest to the mean matrix).
/// A joint is converted when all three of its rotation channels, on distinct axes, are in
/// the layout; any other channel is kept as it is.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "phasecast/model.h"
#include "phasecast/skeleton.h"

namespace phasecast {

/// `skeleton` with each convertible joint's reference rotation Q_j the mean of its local
/// rotation over `frames` (T x channels of skeleton, its file angles; the skeleton's own
/// reference rotations must be the identity). Throws Error when frames is empty or of
/// another width.
Skeleton with_mean_references(const Skeleton& skeleton, const Eigen::MatrixXd& frames);

/// Converts a layout's values (a model's channels, in its order) between the file's
/// angles and the skeleton's reference angles. Allocation-free per frame.
class ReferenceAngles {
 public:
  ReferenceAngles() = default;  ///< converts nothing
  /// Throws Error when a layout name is given twice.
  ReferenceAngles(const Skeleton& skeleton, const std::vector<std::string>& layout);

  /// Whether there is nothing to convert (every reference rotation is the identity).
  bool identity() const { return joints_.empty(); }
  int joints() const { return static_cast<int>(joints_.size()); }

  /// In place, degrees, layout order. A joint with any of its three values NaN becomes
  /// all NaN (unobserved): its rotation is unknown.
  void from_file(Eigen::Ref<Eigen::VectorXd> q) const;
  void to_file(Eigen::Ref<Eigen::VectorXd> q) const;
  /// Every row of frames (T x layout).
  void from_file_rows(Eigen::Ref<Eigen::MatrixXd> frames) const;
  void to_file_rows(Eigen::Ref<Eigen::MatrixXd> frames) const;

 private:
  struct Joint {
    std::array<Eigen::Index, 3> column{};  ///< layout positions, in multiplication order
    std::array<Axis, 3> axis{};
    Eigen::Matrix3d from_file;  ///< P = C^T Q^T C: R(v) = P R(v_file)
  };
  void convert(Eigen::Ref<Eigen::VectorXd> q, bool to_reference) const;
  void convert_rows(Eigen::Ref<Eigen::MatrixXd> frames, bool to_reference) const;
  std::vector<Joint> joints_;
};

/// Between a model's channels (its order) and the file angles a source sends: nothing to
/// convert for a model without a skeleton or without reference rotations.
ReferenceAngles reference_angles_of(const Model& model);

}  // namespace phasecast
