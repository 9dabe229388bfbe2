// Angles from each joint's mean orientation: small and smooth where a file's Euler angles
// sit at gimbal lock, the same joint positions, and back again.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "phasecast/error.h"
#include "phasecast/reference_angles.h"
#include "skeletons.h"

namespace phasecast {
namespace {

/// A chain of two joints with Zrotation Xrotation Yrotation (as Bandai Namco's) and bones
/// along X, and an end site.
Skeleton zxy_chain() {
  Skeleton s;
  s.name = "zxy.bvh";
  s.length_unit_m = 0.01;
  test::add_joint(s, "Hips", -1, Eigen::Vector3d::Zero(), {"rz", "rx", "ry"});
  test::add_joint(s, "Spine", 0, {0.15, 0, 0}, {"rz", "rx", "ry"});
  test::add_joint(s, "Spine_end", 1, {0.2, 0, 0}, {});
  return test::finished(s);
}

/// File angles of a spine bending +-10 degrees about an axis near X = 90 degrees (gimbal
/// lock of Z X Y): Zrotation and Yrotation swing far in opposite directions.
Eigen::MatrixXd bending_frames(int frames) {
  Eigen::MatrixXd out(frames, 6);
  for (int t = 0; t < frames; ++t) {
    const double bend = 10.0 * std::sin(2 * std::numbers::pi * t / 30.0);
    const Eigen::Matrix3d hips = axis_rotation(Axis::z, 90.0) * axis_rotation(Axis::x, 89.0);
    const Eigen::Matrix3d spine = axis_rotation(Axis::x, 88.0) * axis_rotation(Axis::z, bend);
    out.row(t).head<3>() = euler_angles_deg(hips, {Axis::z, Axis::x, Axis::y});
    out.row(t).tail<3>() = euler_angles_deg(spine, {Axis::z, Axis::x, Axis::y});
  }
  return out;
}

TEST(ReferenceAngles, AreSmallWhereTheFilesSitAtGimbalLockAndGiveTheSamePositions) {
  const Skeleton file = zxy_chain();
  const Eigen::MatrixXd frames = bending_frames(60);
  const Eigen::VectorXd spine_file_z = frames.col(3);
  EXPECT_GT(spine_file_z.maxCoeff() - spine_file_z.minCoeff(), 60.0) << "the file's Zrotation swings far";
  const Skeleton referenced = with_mean_references(file, frames);
  const ReferenceAngles angles(referenced, {"Hips.rz", "Hips.rx", "Hips.ry", "Spine.rz", "Spine.rx", "Spine.ry"});
  ASSERT_EQ(angles.joints(), 2);
  Eigen::MatrixXd converted = frames;
  angles.from_file_rows(converted);
  EXPECT_LT(converted.cwiseAbs().maxCoeff(), 11.0) << "a +-10 degree bend is a few small angles";
  SkeletonPose a(file), b(referenced);
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    forward_kinematics(file, frames.row(t).transpose(), a);
    forward_kinematics(referenced, converted.row(t).transpose(), b);
    EXPECT_LT((a.positions_m - b.positions_m).cwiseAbs().maxCoeff(), 1e-12) << "frame " << t;
  }
  Eigen::MatrixXd back = converted;
  angles.to_file_rows(back);
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    forward_kinematics(file, back.row(t).transpose(), a);
    forward_kinematics(file, frames.row(t).transpose(), b);
    EXPECT_LT((a.positions_m - b.positions_m).cwiseAbs().maxCoeff(), 1e-12) << "back to file angles, frame " << t;
  }
}

TEST(ReferenceAngles, AJointWithAnUnobservedChannelIsUnobservedAndOthersAreKept) {
  const Skeleton referenced = with_mean_references(zxy_chain(), bending_frames(30));
  // The layout has Hips whole, Spine without its Yrotation, and a channel of its own order.
  const ReferenceAngles angles(referenced, {"Spine.rx", "Hips.ry", "Hips.rz", "Hips.rx", "Spine.rz"});
  EXPECT_EQ(angles.joints(), 1) << "Spine lacks a channel: kept as it is";
  Eigen::VectorXd q(5);
  q << 88.0, 0.0, 90.0, std::numeric_limits<double>::quiet_NaN(), 5.0;
  angles.from_file(q);
  EXPECT_TRUE(std::isnan(q(1)) && std::isnan(q(2)) && std::isnan(q(3))) << "a Hips value is NaN: all three are";
  EXPECT_EQ(q(0), 88.0);
  EXPECT_EQ(q(4), 5.0);
  EXPECT_TRUE(ReferenceAngles(zxy_chain(), {"Hips.rz", "Hips.rx", "Hips.ry"}).identity())
      << "a file's own skeleton has nothing to convert";
  EXPECT_THROW(ReferenceAngles(referenced, {"Hips.rz", "Hips.rz"}), Error);
  EXPECT_THROW(with_mean_references(referenced, bending_frames(3)), Error) << "references twice";
}

}  // namespace
}  // namespace phasecast
