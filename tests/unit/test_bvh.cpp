// BVH: the format as capture systems write it, every malformed case named by line, and
// our writer read back to the same joint positions.
#include <gtest/gtest.h>

#include <sstream>

#include "phasecast/bvh.h"
#include "phasecast/error.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::with_crlf;

// A scene root above the hips (as Bandai Namco's files have), joints with 6 and 3
// channels in different orders, a name with a space and a dot, End Sites.
const char* kBvh =
    "HIERARCHY\n"
    "ROOT scene\n"
    "{\n"
    "  OFFSET 0 0 0\n"
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "  JOINT Hips\n"
    "  {\n"
    "    OFFSET 0 94 0\n"
    "    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "    JOINT Left Leg.001\n"
    "    {\n"
    "\tOFFSET 10 0 0\n"
    "\tCHANNELS 3 Xrotation Yrotation Zrotation\n"
    "\tEnd Site\n"
    "\t{\n"
    "\t  OFFSET 0 -45 0\n"
    "\t}\n"
    "    }\n"
    "    JOINT Spine\n"
    "    {\n"
    "      OFFSET 0 10 0\n"
    "      CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "      End Site\n"
    "      {\n"
    "        OFFSET 0 50 0\n"
    "      }\n"
    "    }\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.0333333\n"
    "0 0 0 0 0 0  5 90 -3 0 0 0  90 0 0  0 10 0 0 0 0\n"
    "0 0 0 0 0 0  6 90 -3 0 0 90  0 0 0  0 10 0 0 0 0\n";

TEST(Bvh, ReadsTheHierarchyAndNamesChannelsByJoint) {
  const BvhMotion m = parse_bvh_text(kBvh, "walk.bvh");
  const Skeleton& s = m.skeleton;
  ASSERT_EQ(s.joint_count(), 6);  // scene, Hips, Left Leg.001, its end, Spine, its end
  EXPECT_EQ(s.joints[2].name, "Left Leg.001");
  EXPECT_EQ(s.joints[3].name, "Left Leg.001_end");
  EXPECT_TRUE(s.joints[3].end_site);
  ASSERT_EQ(s.channel_count(), 21);
  EXPECT_EQ(s.channels[3].name, "scene.rz");
  EXPECT_EQ(s.channels[12].name, "Left Leg.001.rx");
  EXPECT_EQ(s.channels[14].name, "Left Leg.001.rz");
  EXPECT_DOUBLE_EQ(m.frame_time_s, 0.0333333);
  EXPECT_EQ(m.frames.rows(), 2);
  EXPECT_DOUBLE_EQ(m.frames(1, 6), 6.0);
  EXPECT_DOUBLE_EQ(s.length_unit_m, 0.01) << "centimetres unless said";
  EXPECT_TRUE(s.joints[2].offset_m.isApprox(Eigen::Vector3d(0.1, 0, 0)));
}

TEST(Bvh, PositionChannelsReplaceTheOffset) {
  const BvhMotion m = parse_bvh_text(kBvh, "walk.bvh");
  SkeletonPose pose(m.skeleton);
  forward_kinematics(m.skeleton, m.frames.row(0).transpose(), pose);
  // Hips at its channels (5, 90, -3) cm, not at OFFSET + channels (0.05, 1.84, -0.03) m.
  EXPECT_TRUE(pose.positions_m.col(1).isApprox(Eigen::Vector3d(0.05, 0.90, -0.03), 1e-12));
  // The leg's Xrotation 90 turns its end site (0, -45, 0) cm to (0, 0, -45) cm.
  EXPECT_TRUE(pose.positions_m.col(3).isApprox(Eigen::Vector3d(0.15, 0.90, -0.48), 1e-12));
  // Frame 2: the hips turn 90 about their Y (the last of Zrotation Xrotation Yrotation).
  forward_kinematics(m.skeleton, m.frames.row(1).transpose(), pose);
  EXPECT_TRUE(pose.positions_m.col(2).isApprox(Eigen::Vector3d(0.06, 0.90, -0.13), 1e-12));
}

TEST(Bvh, CrlfAndTabsReadTheSame) {
  const BvhMotion lf = parse_bvh_text(kBvh, "lf.bvh");
  const BvhMotion crlf = parse_bvh_text(with_crlf(kBvh), "crlf.bvh");
  EXPECT_EQ(crlf.skeleton.channel_count(), lf.skeleton.channel_count());
  EXPECT_EQ(crlf.frames, lf.frames);
  EXPECT_TRUE(is_bvh_text(with_crlf(kBvh)));
  EXPECT_FALSE(is_bvh_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\n"));
}

TEST(Bvh, UnitsAreSaid) {
  const BvhMotion m = parse_bvh_text(kBvh, "walk.bvh", BvhUnits{0.0254});
  EXPECT_TRUE(m.skeleton.joints[2].offset_m.isApprox(Eigen::Vector3d(0.254, 0, 0)));
  EXPECT_THROW(parse_bvh_text(kBvh, "walk.bvh", BvhUnits{0.0}), Error);
}

TEST(Bvh, ClipSplitsTheRootChainFromTheJoints) {
  const MotionClip clip = motion_clip(parse_bvh_text(kBvh, "walk.bvh"), "walk");
  // scene has one child (Hips), Hips branches: both are the root.
  ASSERT_EQ(clip.root_channels.size(), 12u);
  EXPECT_EQ(clip.root_channels[6], "Hips.tx");
  // Joint channels: the rotations below the root, in file order; Spine's positions are bone lengths.
  const std::vector<std::string> expected{"Left Leg.001.rx", "Left Leg.001.ry", "Left Leg.001.rz", "Spine.rz", "Spine.rx",
                                          "Spine.ry"};
  EXPECT_EQ(clip.joint_channels, expected);
  EXPECT_EQ(clip.rate_hz, 30.0) << "0.0333333 s is 1/30 s written with 6 digits";
  EXPECT_EQ(clip.joints.rows(), 2);
  EXPECT_DOUBLE_EQ(clip.joints(0, 0), 90.0);
  // Every frame of the clip back on its skeleton: Spine's translation from the first frame.
  const Eigen::MatrixXd full = skeleton_frames(clip);
  EXPECT_DOUBLE_EQ(full(0, clip.skeleton->find_channel("Spine.ty")), 10.0);
  EXPECT_EQ(full.row(1), parse_bvh_text(kBvh, "walk.bvh").frames.row(1));
}

/// The ParseError of `text`, which must fail.
ParseError parse_error(const std::string& text) {
  try {
    parse_bvh_text(text, "bad.bvh");
  } catch (const ParseError& e) {
    return e;
  }
  ADD_FAILURE() << "parsed without an error:\n" << text;
  return ParseError("bad.bvh", -1, "none");
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

void expect_error(const std::string& text, int line, const std::string& says) {
  const ParseError e = parse_error(text);
  EXPECT_EQ(e.line(), line) << e.what();
  EXPECT_NE(e.message().find(says), std::string::npos) << "expected '" << says << "' in: " << e.what();
  EXPECT_EQ(e.file(), "bad.bvh");
}

TEST(Bvh, MalformedFilesAreNamedByLine) {
  const std::string good = kBvh;
  expect_error(replaced(good, "  5 90 -3 0 0 0  90 0 0", "  5 90 -3 0 0 0  90 0"), 33,
               "frame 1: expected 21 values (one per channel), got 20");
  expect_error(replaced(good, "Zposition Zrotation Xrotation Yrotation\n  JOINT", "Zposition Zrotation Xrotation Wrotation\n  JOINT"),
               5, "unknown channel 'Wrotation'");
  expect_error(replaced(good, "\t}\n    }\n", "\t}\n"), 2, "unbalanced braces: joint 'scene' opened here is never closed");
  expect_error(replaced(good, "  }\n}\nMOTION", "  }\n}\n}\nMOTION"), 30, "unbalanced brace: '}' closes nothing");
  expect_error(good.substr(0, good.find("MOTION")), 30, "missing MOTION section");
  expect_error(replaced(good, "Frames: 2", "Frames: 3"), 35, "'Frames: 3' (line 31) but the file ends after 2 frames");
  expect_error(replaced(good, "Frames: 2", "Frames: 1"), 34, "'Frames: 1' (line 31) but more lines follow");
  expect_error(replaced(good, "6 90 -3 0 0 90", "6 nan -3 0 0 90"), 34, "frame 2: value 8 (Hips.ty) is not a finite number: 'nan'");
  expect_error(replaced(good, "6 90 -3 0 0 90", "6 90 -3 0 zero 90"), 34, "value 11 (Hips.rx) is not a finite number: 'zero'");
  expect_error(replaced(good, "CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"), 13, "CHANNELS says 4 but lists 3 names");
  expect_error(replaced(good, "Frame Time: 0.0333333", "Frame Time: 0"), 32, "Frame Time must be a positive number");
  expect_error(replaced(good, "\tOFFSET 10 0 0\n", ""), 10, "joint 'Left Leg.001' has no OFFSET");
  expect_error(replaced(good, "JOINT Spine", "JOINT Hips"), 19, "joint 'Hips' is defined twice");
  expect_error("ROOT x\n", 1, "expected 'HIERARCHY'");
}

/// Writes `frames` of `skeleton`, reads them back, and checks every joint lands within
/// `tolerance_m` of where the original frames put it.
void expect_round_trip(const Skeleton& skeleton, const Eigen::MatrixXd& frames, double tolerance_m) {
  std::ostringstream out;
  write_bvh(out, skeleton, frames, 1 / 120.0);
  const BvhMotion back = parse_bvh_text(out.str(), "written.bvh");
  ASSERT_EQ(back.skeleton.joint_count(), skeleton.joint_count());
  ASSERT_EQ(back.frames.rows(), frames.rows());
  EXPECT_NEAR(back.frame_time_s, 1 / 120.0, 1e-12);
  SkeletonPose a(skeleton), b(back.skeleton);
  double worst = 0;
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    forward_kinematics(skeleton, frames.row(t).transpose(), a);
    forward_kinematics(back.skeleton, back.frames.row(t).transpose(), b);
    worst = std::max(worst, (a.positions_m - b.positions_m).colwise().norm().maxCoeff());
  }
  EXPECT_LT(worst, tolerance_m);
}

TEST(Bvh, WrittenFilesReadBackToTheSamePositions) {
  const BvhMotion m = parse_bvh_text(kBvh, "walk.bvh");
  expect_round_trip(m.skeleton, m.frames, 1e-7);
  Eigen::MatrixXd varied = m.frames;
  varied.row(1).setLinSpaced(-170, 170);
  expect_round_trip(m.skeleton, varied, 1e-7);
}

}  // namespace
}  // namespace phasecast
