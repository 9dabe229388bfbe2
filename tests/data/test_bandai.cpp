// Data tests on Bandai Namco's BVH takes in PHASECAST_DATA/bandai (skipped when absent):
// another capture system's skeleton, frame rate and file layout. Every take parses as its
// manifest says, and forward kinematics puts a person of human height moving at a human
// speed in it.
#include <gtest/gtest.h>

#include <algorithm>

#include "data_support.h"
#include "phasecast/bvh.h"
#include "phasecast/skeleton.h"

namespace phasecast {
namespace {

struct Body {
  double height_m = 0;   ///< median over frames: head end above the lowest foot point
  double speed_m_s = 0;  ///< the hips' path over the ground (Y up) per second
  double stance_slide_m_s = 0;  ///< the slower ball of the foot's speed over the ground, first quartile
};

Body body_of(const BvhMotion& m) {
  const Skeleton& s = m.skeleton;
  const int head = s.find_joint("Head_end"), hips = s.find_joint("Hips");
  const int feet[] = {s.find_joint("Foot_L"), s.find_joint("Foot_R"), s.find_joint("Toes_L_end"), s.find_joint("Toes_R_end")};
  const int balls[] = {s.find_joint("Toes_L"), s.find_joint("Toes_R")};
  SkeletonPose pose(s);
  std::vector<double> heights, slides;
  Eigen::Matrix3Xd previous;
  double path = 0;
  Eigen::Vector3d last = Eigen::Vector3d::Zero();
  const Eigen::Index step = 3;  // 0.1 s at 30 Hz
  for (Eigen::Index t = 0; t < m.frames.rows(); ++t) {
    forward_kinematics(s, m.frames.row(t).transpose(), pose);
    double lowest = 1e9;
    for (int f : feet) lowest = std::min(lowest, pose.positions_m(1, f));
    heights.push_back(pose.positions_m(1, head) - lowest);
    if (t > 0) {  // the slower foot is the one on the floor
      double slower = 1e9;
      for (int ball : balls) {
        const Eigen::Vector3d moved = pose.positions_m.col(ball) - previous.col(ball);
        slower = std::min(slower, Eigen::Vector2d(moved.x(), moved.z()).norm() / m.frame_time_s);
      }
      slides.push_back(slower);
    }
    previous = pose.positions_m;
    if (t % step == 0) {
      const Eigen::Vector3d x = pose.positions_m.col(hips);
      if (t > 0) path += Eigen::Vector2d(x.x() - last.x(), x.z() - last.z()).norm();
      last = x;
    }
  }
  std::nth_element(heights.begin(), heights.begin() + static_cast<long>(heights.size() / 2), heights.end());
  const double span_s = static_cast<double>((m.frames.rows() - 1) / step * step) * m.frame_time_s;
  std::nth_element(slides.begin(), slides.begin() + static_cast<long>(slides.size() / 4), slides.end());
  return {heights[heights.size() / 2], span_s > 0 ? path / span_s : 0.0, slides[slides.size() / 4]};
}

TEST(BandaiData, EveryTakeParsesAsItsManifestSays) {
  PHASECAST_REQUIRE_BANDAI();
  const auto takes = test::bandai_manifest();
  ASSERT_EQ(takes.size(), 60u);
  for (const auto& take : takes) {
    const BvhMotion m = parse_bvh(test::bandai_dir() / take.file);
    EXPECT_EQ(m.frames.rows(), take.frames) << take.file;
    EXPECT_DOUBLE_EQ(m.frame_time_s, take.frame_time_s) << take.file;
    EXPECT_EQ(m.rate_hz(), 30.0) << take.file;
    EXPECT_EQ(m.skeleton.joint_count() - 5, 22) << take.file << ": 22 joints and 5 end sites";
    EXPECT_EQ(m.skeleton.channel_count(), 132) << take.file;
    // The non-root joints' position channels hold their bone offsets: constant over the take.
    const MotionClip clip = motion_clip(m, take.file);
    EXPECT_EQ(clip.root_channels.size(), 12u) << take.file << ": joint_Root and Hips place the body";
    EXPECT_EQ(clip.joint_channels.size(), 60u) << take.file;
    for (int c = 0; c < m.skeleton.channel_count(); ++c) {
      const SkeletonChannel& ch = m.skeleton.channels[static_cast<size_t>(c)];
      if (ch.rotation || ch.joint <= 1) continue;
      const auto column = m.frames.col(c);
      EXPECT_LT(column.maxCoeff() - column.minCoeff(), 1e-3) << take.file << ": " << ch.name << " varies (cm)";
    }
  }
}

TEST(BandaiData, ForwardKinematicsGivesHumanHeightsAndSpeeds) {
  PHASECAST_REQUIRE_BANDAI();
  for (const auto& take : test::bandai_manifest()) {
    const Body b = body_of(parse_bvh(test::bandai_dir() / take.file));
    std::cout << take.file << ": " << b.height_m << " m tall, " << b.speed_m_s << " m/s, planted foot slides "
              << b.stance_slide_m_s << " m/s\n";
    // 1.17-1.47 m: bent knees and a forward lean in motion, not a standing height.
    EXPECT_GT(b.height_m, 1.1) << take.file;
    EXPECT_LT(b.height_m, 1.9) << take.file;
    // The foot on the floor stays put (0.003-0.05 m/s on walks, up to 0.33 on dashes):
    // the rotations compose in the order the file lists them.
    EXPECT_LT(b.stance_slide_m_s, take.motion == "walk" ? 0.10 : 0.40) << take.file;
    if (take.motion == "walk") {
      EXPECT_GT(b.speed_m_s, 0.3) << take.file;
      EXPECT_LT(b.speed_m_s, 2.5) << take.file;
    } else {
      EXPECT_GT(b.speed_m_s, 1.5) << take.file;
      EXPECT_LT(b.speed_m_s, 9.0) << take.file;
    }
  }
}

}  // namespace
}  // namespace phasecast
