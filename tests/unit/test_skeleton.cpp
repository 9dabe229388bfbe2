// Skeleton and forward kinematics: poses worked out by hand, every rotation order, the
// ASF convention, and the Jacobian against finite differences.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "phasecast/error.h"
#include "phasecast/mocap.h"
#include "phasecast/skeleton.h"
#include "skeletons.h"

namespace phasecast {
namespace {

using test::add_joint;
using test::finished;

Eigen::Vector3d position(const Skeleton& s, const Eigen::VectorXd& values, const std::string& joint) {
  SkeletonPose pose(s);
  forward_kinematics(s, values, pose);
  return pose.positions_m.col(s.find_joint(joint));
}

TEST(Skeleton, SingleBoneTurnsAboutItsJoint) {
  Skeleton s;
  s.name = "one bone";
  add_joint(s, "root", -1, Eigen::Vector3d::Zero(), {"rz"});
  add_joint(s, "root_end", 0, {1, 0, 0}, {});
  s = finished(s);
  EXPECT_TRUE(position(s, Eigen::VectorXd::Constant(1, 90.0), "root_end").isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  EXPECT_TRUE(position(s, Eigen::VectorXd::Constant(1, 180.0), "root_end").isApprox(Eigen::Vector3d(-1, 0, 0), 1e-12));
}

TEST(Skeleton, ChainComposesParentRotationThenOffset) {
  Skeleton s;
  s.name = "chain";
  add_joint(s, "a", -1, Eigen::Vector3d::Zero(), {"rz"});
  add_joint(s, "b", 0, {1, 0, 0}, {"rz"});
  add_joint(s, "b_end", 1, {1, 0, 0}, {});
  s = finished(s);
  const Eigen::Vector2d values(90.0, 90.0);
  // a turns everything by 90 about z: b at (0, 1, 0); b turns its bone by another 90.
  EXPECT_TRUE(position(s, values, "b").isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  EXPECT_TRUE(position(s, values, "b_end").isApprox(Eigen::Vector3d(-1, 1, 0), 1e-12));
  EXPECT_EQ(s.joints[0].subtree_end, 3);
  EXPECT_EQ(s.joints[1].subtree_end, 3);
}

TEST(Skeleton, EveryRotationOrderMultipliesInTheListedOrder) {
  const std::vector<std::vector<std::string>> orders = {{"rx", "ry", "rz"}, {"rx", "rz", "ry"}, {"ry", "rx", "rz"},
                                                        {"ry", "rz", "rx"}, {"rz", "rx", "ry"}, {"rz", "ry", "rx"}};
  const Eigen::Vector3d angles_deg(30.0, -50.0, 70.0);
  for (const auto& order : orders) {
    Skeleton s;
    s.name = order[0] + order[1] + order[2];
    add_joint(s, "j", -1, Eigen::Vector3d::Zero(), order);
    add_joint(s, "j_end", 0, {0.3, -0.2, 0.5}, {});
    s = finished(s);
    Eigen::Matrix3d expected = Eigen::Matrix3d::Identity();
    std::array<Axis, 3> axes{};
    for (size_t k = 0; k < 3; ++k) {
      axes[k] = static_cast<Axis>(order[k][1] - 'x');
      expected *= Eigen::AngleAxisd(angles_deg(static_cast<int>(k)) * M_PI / 180, Eigen::Vector3d::Unit(order[k][1] - 'x'))
                      .toRotationMatrix();
    }
    SkeletonPose pose(s);
    forward_kinematics(s, angles_deg, pose);
    EXPECT_TRUE(pose.orientations[0].isApprox(expected, 1e-12)) << s.name;
    EXPECT_TRUE(pose.positions_m.col(1).isApprox(expected * Eigen::Vector3d(0.3, -0.2, 0.5), 1e-12)) << s.name;
    // The decomposition gives back the angles (the middle one is within +-90), and near the
    // identity small angles, never their 180-degree twins.
    EXPECT_TRUE(euler_angles_deg(expected, axes).isApprox(angles_deg, 1e-9)) << s.name;
    const Eigen::Vector3d small(-5.0, 3.0, -2.0);
    const Eigen::Matrix3d near_identity = axis_rotation(axes[0], small(0)) * axis_rotation(axes[1], small(1)) *
                                          axis_rotation(axes[2], small(2));
    EXPECT_TRUE(euler_angles_deg(near_identity, axes).isApprox(small, 1e-9)) << s.name;
  }
}

TEST(Skeleton, TranslationChannelsReplaceTheOffsetAxisByAxis) {
  Skeleton s;
  s.name = "hips";
  s.length_unit_m = 0.01;  // centimetres
  add_joint(s, "scene", -1, Eigen::Vector3d::Zero(), {});
  add_joint(s, "hips", 0, {0.0, 0.94, 0.0}, {"tx", "ty"});  // no tz: z stays the offset's
  s.joints[1].offset_m.z() = 0.05;
  s = finished(s);
  EXPECT_DOUBLE_EQ(s.rest_values(1), 94.0) << "a translation's rest value is its offset, in length units";
  const Eigen::Vector2d values(120.0, 90.0);
  EXPECT_TRUE(position(s, values, "hips").isApprox(Eigen::Vector3d(1.2, 0.9, 0.05), 1e-12))
      << "the values replace the offset (0.9 m, not 0.94 + 0.9)";
}

TEST(Skeleton, PreRotationTurnsTheChannelAxes) {
  // C = Rz(90) maps x to y: C Rx(t) C^T turns about y.
  Skeleton s;
  s.name = "pre-rotated";
  add_joint(s, "j", -1, Eigen::Vector3d::Zero(), {"rx"}, axis_rotation(Axis::z, 90.0));
  add_joint(s, "j_end", 0, {1, 0, 0}, {});
  s = finished(s);
  SkeletonPose pose(s);
  forward_kinematics(s, Eigen::VectorXd::Constant(1, 90.0), pose);
  EXPECT_TRUE(pose.positions_m.col(1).isApprox(Eigen::Vector3d(0, 0, -1), 1e-12));
  EXPECT_TRUE(pose.channel_axes_world.col(0).isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
}

/// A random tree of 3-rotation joints under a 6-channel root, pre-rotations included.
Skeleton random_skeleton(std::mt19937& rng, int joints) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<std::string> orders[] = {{"rz", "rx", "ry"}, {"rx", "ry", "rz"}, {"ry", "rz", "rx"}};
  Skeleton s;
  s.name = "random";
  s.length_unit_m = 0.01;
  add_joint(s, "root", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "rz", "rx", "ry"});
  for (int j = 1; j < joints; ++j) {
    const int parent = std::uniform_int_distribution<int>(0, j - 1)(rng);
    const Eigen::Matrix3d pre = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized().toRotationMatrix();
    add_joint(s, "j" + std::to_string(j), parent, Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.3,
              orders[j % 3], pre);
  }
  // Depth-first order: rebuild by visiting children in index order.
  Skeleton dfs;
  dfs.name = s.name;
  dfs.length_unit_m = s.length_unit_m;
  std::vector<int> new_index(s.joints.size(), -1);
  std::function<void(int)> visit = [&](int j) {
    const SkeletonJoint& old = s.joints[static_cast<size_t>(j)];
    std::vector<std::string> dofs;
    for (int c : old.rotation_channels) dofs.push_back(s.channels[static_cast<size_t>(c)].name.substr(old.name.size() + 1));
    if (j == 0) dofs.insert(dofs.begin(), {"tx", "ty", "tz"});
    new_index[static_cast<size_t>(j)] = add_joint(dfs, old.name, old.parent < 0 ? -1 : new_index[static_cast<size_t>(old.parent)],
                                                  old.offset_m, dofs, old.pre_rotation);
    for (int d = 0; d < s.joint_count(); ++d)
      if (s.joints[static_cast<size_t>(d)].parent == j) visit(d);
  };
  visit(0);
  return finished(dfs);
}

TEST(Skeleton, JacobianMatchesFiniteDifferences) {
  std::mt19937 rng(7);
  const Skeleton s = random_skeleton(rng, 12);
  std::uniform_real_distribution<double> angle(-120.0, 120.0);
  Eigen::VectorXd values(s.channel_count());
  for (Eigen::Index c = 0; c < values.size(); ++c) values(c) = angle(rng);
  SkeletonPose pose(s);
  forward_kinematics(s, values, pose);
  Eigen::MatrixXd dx_dv(3 * s.joint_count(), s.channel_count());
  position_jacobian(s, pose, dx_dv);
  const double h = 1e-4;  // degrees or centimetres
  SkeletonPose plus(s), minus(s);
  for (int c = 0; c < s.channel_count(); ++c) {
    Eigen::VectorXd vp = values, vm = values;
    vp(c) += h;
    vm(c) -= h;
    forward_kinematics(s, vp, plus);
    forward_kinematics(s, vm, minus);
    const Eigen::MatrixXd numeric = (plus.positions_m - minus.positions_m) / (2 * h);
    for (int j = 0; j < s.joint_count(); ++j)
      EXPECT_LT((dx_dv.block<3, 1>(3 * j, c) - numeric.col(j)).norm(), 1e-9)
          << "joint " << s.joints[static_cast<size_t>(j)].name << ", channel " << s.channels[static_cast<size_t>(c)].name;
  }
  EXPECT_GT(dx_dv.cwiseAbs().maxCoeff(), 1e-3) << "the Jacobian is not all zeros";
}

TEST(Skeleton, ValidateNamesTheFault) {
  Skeleton s;
  s.name = "bad";
  add_joint(s, "a", -1, Eigen::Vector3d::Zero(), {"rz"});
  add_joint(s, "b", 0, {1, 0, 0}, {"rx"});
  finish_skeleton(s);
  Skeleton skewed = s;
  skewed.joints[1].pre_rotation(0, 1) = 0.5;
  EXPECT_THROW(skewed.validate(), Error);
  Skeleton twice = s;
  twice.joints[1].name = "a";
  try {
    twice.validate();
    FAIL() << "a duplicate joint name passed";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("joint 'a' is given twice"), std::string::npos) << e.what();
  }
  Skeleton misnamed = s;
  misnamed.channels[1].name = "b.ry";
  EXPECT_THROW(misnamed.validate(), Error);
  Skeleton out_of_order = s;
  out_of_order.joints[1].parent = 1;
  EXPECT_THROW(out_of_order.validate(), Error);
  SkeletonPose small;
  EXPECT_THROW(forward_kinematics(s, Eigen::Vector2d::Zero(), small), Error) << "an unsized pose";
}

const char* kTwoBoneAsf = R"(:version 1.10
:name test
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name thigh
     direction 0 -1 0
     length 9
     axis 0 0 20 XYZ
    dof rx ry rz
  end
  begin
     id 2
     name shin
     direction 0.342 -0.940 0
     length 4.5
     axis 10 0 20 XYZ
    dof rx
  end
:hierarchy
  begin
    root thigh
    thigh shin
  end
)";

TEST(Skeleton, AsfBonesFollowTheAcclaimConvention) {
  const AsfSkeleton asf = parse_asf_text(kTwoBoneAsf, "two.asf");
  const Skeleton s = skeleton_from_asf(asf);
  ASSERT_EQ(s.joint_count(), 4);  // root, thigh, shin, shin_end
  EXPECT_EQ(s.joints[3].name, "shin_end");
  EXPECT_TRUE(s.joints[3].end_site);
  EXPECT_DOUBLE_EQ(s.length_unit_m, 0.0254 / 0.45);
  // Values in the skeleton's channel order: root tx ty tz rx ry rz, thigh rx ry rz, shin rx.
  Eigen::VectorXd v(10);
  v << 10, 20, 30, 5, -10, 15, 30, -20, 10, 45;
  SkeletonPose pose(s);
  forward_kinematics(s, v, pose);
  // By hand: global = parent C M C^T, M from d1 d2 d3 as R_d3 R_d2 R_d1, C from XYZ as Rz Ry Rx;
  // each bone is direction x length in the global frame, from its parent's end.
  auto R = [](Axis a, double d) { return axis_rotation(a, d); };
  const double unit = 0.0254 / 0.45;
  const Eigen::Matrix3d root = R(Axis::z, 15) * R(Axis::y, -10) * R(Axis::x, 5);
  const Eigen::Matrix3d c_thigh = R(Axis::z, 20);
  const Eigen::Matrix3d thigh = root * c_thigh * (R(Axis::z, 10) * R(Axis::y, -20) * R(Axis::x, 30)) * c_thigh.transpose();
  const Eigen::Matrix3d c_shin = R(Axis::z, 20) * R(Axis::x, 10);
  const Eigen::Matrix3d shin = thigh * c_shin * R(Axis::x, 45) * c_shin.transpose();
  const Eigen::Vector3d hip = Eigen::Vector3d(10, 20, 30) * unit;
  const Eigen::Vector3d knee = hip + thigh * Eigen::Vector3d(0, -1, 0) * 9 * unit;
  const Eigen::Vector3d ankle = knee + shin * Eigen::Vector3d(0.342, -0.940, 0) * 4.5 * unit;
  EXPECT_TRUE(pose.positions_m.col(1).isApprox(hip, 1e-12));
  EXPECT_TRUE(pose.positions_m.col(2).isApprox(knee, 1e-12));
  EXPECT_TRUE(pose.positions_m.col(3).isApprox(ankle, 1e-12));
}

TEST(Skeleton, AsfHierarchyFaultsAreNamed) {
  std::string cyclic = kTwoBoneAsf;
  cyclic.replace(cyclic.find("thigh shin"), 10, "thigh shin\n    shin thigh");
  try {
    skeleton_from_asf(parse_asf_text(cyclic, "cyclic.asf"));
    FAIL() << "a cycle passed";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("reaches bone 'thigh' twice"), std::string::npos) << e.what();
  }
  std::string orphan = kTwoBoneAsf;
  orphan.replace(orphan.find("    thigh shin\n"), 15, "");
  EXPECT_THROW(skeleton_from_asf(parse_asf_text(orphan, "orphan.asf")), Error);
}

}  // namespace
}  // namespace phasecast
