// Root motion over the floor: a root whose path, heading and tilt are known by
// construction, its forward axis learned whichever way the skeleton points it.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "phasecast/error.h"
#include "phasecast/root_motion.h"
#include "skeletons.h"

namespace phasecast {
namespace {

constexpr double kPi = std::numbers::pi;

/// A root with position and Y-then-X rotation channels (yaw, then pitch about its own X),
/// over two legs: the root of a body whose forward axis is its own +X.
Skeleton walker() {
  Skeleton s;
  s.name = "walker";
  test::add_joint(s, "root", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "ry", "rz"});
  test::add_joint(s, "leg_l", 0, {0, -0.1, 0.1}, {"rx"});
  test::add_joint(s, "leg_l_end", 1, {0, -0.8, 0}, {});
  test::add_joint(s, "leg_r", 0, {0, -0.1, -0.1}, {"rx"});
  test::add_joint(s, "leg_r_end", 3, {0, -0.8, 0}, {});
  return test::finished(s);
}

/// Frames of a walk along a circle of radius r_m at speed_m_s, at height_m, facing along
/// the path (the root's +X ahead), its nose bobbing by pitch_deg about its own Z twice a
/// second (a whole number of bobs in whole seconds: the mean direction of travel in the
/// root's frame is its +X).
Eigen::MatrixXd circle_walk(double speed_m_s, double r_m, double height_m, double pitch_deg, double seconds,
                            double rate_hz) {
  const auto T = static_cast<Eigen::Index>(seconds * rate_hz) + 1;
  Eigen::MatrixXd frames = Eigen::MatrixXd::Zero(T, 7);
  for (Eigen::Index t = 0; t < T; ++t) {
    const double a = speed_m_s * static_cast<double>(t) / rate_hz / r_m;  // the angle travelled about +Y
    // Position on the circle; the tangent (direction of travel) is (cos a, 0, -sin a).
    frames(t, 0) = r_m * std::sin(a);
    frames(t, 1) = height_m;
    frames(t, 2) = r_m * std::cos(a);
    frames(t, 3) = a * 180.0 / kPi;  // yaw: the root's +X turns with the tangent
    frames(t, 4) = pitch_deg * std::sin(2.0 * kPi * 2.0 * static_cast<double>(t) / rate_hz);  // +: +X tips up
  }
  return frames;
}

TEST(RootMotion, TheBodyRootIsTheLastJointOfTheRootChain) {
  Skeleton s;
  s.name = "chain";
  test::add_joint(s, "scene", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz"});
  test::add_joint(s, "hips", 0, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "rz", "rx", "ry"});
  test::add_joint(s, "spine", 1, {0, 0.1, 0}, {"rx"});
  test::add_joint(s, "spine_end", 2, {0, 0.1, 0}, {});
  test::add_joint(s, "leg", 1, {0.1, 0, 0}, {"rx"});
  test::add_joint(s, "leg_end", 4, {0, -0.5, 0}, {});
  s = test::finished(s);
  EXPECT_EQ(body_root_joint(s), 1);
  EXPECT_EQ(root_chain_channels(s), (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8}));
  EXPECT_EQ(body_root_joint(walker()), 0);
}

TEST(RootMotion, ACircleWalkGivesItsSpeedTurnHeightAndTilt) {
  const Skeleton s = walker();
  const double rate = 60.0, speed = 1.4, r = 5.0;
  const Eigen::MatrixXd frames = circle_walk(speed, r, 0.95, 8.0, 4.0, rate);
  const RootFrame root = learn_root_frame(s, {{frames, rate}});
  EXPECT_EQ(root.joint, 0);
  EXPECT_LT((root.forward_local - Eigen::Vector3d::UnitX()).norm(), 0.02) << root.forward_local.transpose();
  // Facing +X with +Y up, the person's left is Y x X = -Z.
  EXPECT_LT((root.lateral_local + Eigen::Vector3d::UnitZ()).norm(), 0.02) << root.lateral_local.transpose();
  const Eigen::MatrixXd m = root_motion(s, root, frames, rate);
  ASSERT_EQ(m.cols(), 1 + kRootMotionChannels);
  const double turn_deg_s = speed / r * 180.0 / kPi;  // about +Y: the heading rises
  for (Eigen::Index t = 1; t < m.rows(); ++t) {
    EXPECT_NEAR(m(t, 1), speed, 1e-3) << t;
    EXPECT_NEAR(m(t, 2), 0.0, speed * speed / r / rate) << t;  // a chord leans inwards by half a step's turn
    EXPECT_NEAR(m(t, 3), turn_deg_s, 1e-6) << t;
    EXPECT_NEAR(m(t, 4), 0.95, 1e-12) << t;
    EXPECT_NEAR(m(t, 5), frames(t, 4), 0.05) << t;  // the bob, against an axis learned within 0.02
    EXPECT_NEAR(m(t, 6), 0.0, 0.05) << t;
  }
  EXPECT_EQ(m.row(0).segment(1, 3), m.row(1).segment(1, 3)) << "frame 0 takes frame 1's step";
  // The heading is the tangent's angle about +Y from +Z, wrapped: it passes +-pi here.
  const double a_end = speed * 4.0 / r;
  EXPECT_NEAR(std::remainder(m(m.rows() - 1, 0) - (a_end + kPi / 2.0), 2.0 * kPi), 0.0, 1e-9);
}

TEST(RootMotion, AStandingOrPacingRootHasNoForwardAxisAndSaysSo) {
  const Skeleton s = walker();
  Eigen::MatrixXd standing = Eigen::MatrixXd::Zero(30, 7);
  standing.col(1).setConstant(0.9);
  try {
    learn_root_frame(s, {{standing, 30.0}});
    FAIL() << "a root that never moves gave a forward axis";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("never moves faster than 0.2 m/s"), std::string::npos) << e.what();
  }
  Eigen::MatrixXd pacing = Eigen::MatrixXd::Zero(64, 7);  // back and forth along +X, facing +X throughout
  for (Eigen::Index t = 0; t < pacing.rows(); ++t) pacing(t, 0) = 0.5 * std::sin(2.0 * kPi * static_cast<double>(t) / 16.0);
  EXPECT_THROW(learn_root_frame(s, {{pacing, 30.0}}), Error);
  EXPECT_THROW(root_motion(s, RootFrame{}, standing.topRows(1), 30.0), Error);
  EXPECT_THROW(root_motion(s, RootFrame{}, standing.leftCols(6), 30.0), Error);
}

}  // namespace
}  // namespace phasecast
