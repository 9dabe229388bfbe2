// Forward kinematics on the real CMU trials (PHASECAST_DATA/cmu, skipped when absent):
// bones keep their length, people have human heights and speeds, the stance foot stays
// put on the floor, and our BVH export reads back to the same positions.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <sstream>

#include "data_support.h"
#include "phasecast/bvh.h"
#include "phasecast/mocap.h"
#include "phasecast/root_motion.h"
#include "phasecast/skeleton.h"

namespace phasecast {
namespace {

/// Every joint of every frame (3 x joints per frame) of a clip.
std::vector<Eigen::Matrix3Xd> positions(const MotionClip& clip) {
  const Eigen::MatrixXd values = skeleton_frames(clip);
  SkeletonPose pose(*clip.skeleton);
  std::vector<Eigen::Matrix3Xd> out;
  for (Eigen::Index t = 0; t < values.rows(); ++t) {
    forward_kinematics(*clip.skeleton, values.row(t).transpose(), pose);
    out.push_back(pose.positions_m);
  }
  return out;
}

struct Gait {
  double root_speed_m_s = 0;   ///< horizontal path length of the root over the duration
  double stance_slide_m_s = 0; ///< the slower foot's horizontal speed, first quartile over frames
  double worst_return_m = 0;   ///< per foot, the highest of its lowest points in each window
};

/// Y is up in the CMU captures. `window_s`: longer than a gait cycle.
Gait gait_of(const MotionClip& clip, double window_s) {
  const auto x = positions(clip);
  const Skeleton& s = *clip.skeleton;
  const int toes[2] = {s.find_joint("ltoes"), s.find_joint("rtoes")};  // the balls of the feet
  const int root = 0;
  double floor = 1e9;
  for (const auto& frame : x) floor = std::min({floor, frame(1, toes[0]), frame(1, toes[1])});
  Gait g;
  const auto step = static_cast<size_t>(clip.rate_hz / 10);  // path length over 0.1 s steps
  double path = 0;
  for (size_t t = step; t < x.size(); t += step)
    path += Eigen::Vector2d(x[t](0, root) - x[t - step](0, root), x[t](2, root) - x[t - step](2, root)).norm();
  g.root_speed_m_s = path / (static_cast<double>((x.size() - 1) / step * step) / clip.rate_hz);
  // Over 1/30 s: some CMU trials repeat each frame of a 60 Hz capture.
  const auto dt = static_cast<size_t>(clip.rate_hz / 30);
  std::vector<double> slides;
  for (size_t t = dt; t < x.size(); ++t) {
    auto speed = [&](int toe) {
      return Eigen::Vector2d(x[t](0, toe) - x[t - dt](0, toe), x[t](2, toe) - x[t - dt](2, toe)).norm() * 30;
    };
    slides.push_back(std::min(speed(toes[0]), speed(toes[1])));  // the slower foot is the one on the floor
  }
  // The first quartile: frames with a foot planted (a run is in the air up to a third of the time).
  std::nth_element(slides.begin(), slides.begin() + static_cast<long>(slides.size() / 4), slides.end());
  g.stance_slide_m_s = slides.empty() ? 1e9 : slides[slides.size() / 4];
  const auto window = std::min(x.size(), static_cast<size_t>(window_s * clip.rate_hz));
  for (int toe : toes)
    for (size_t start = 0; start + window <= x.size(); start += window) {
      double lowest = 1e9;
      for (size_t t = start; t < start + window; ++t) lowest = std::min(lowest, x[t](1, toe));
      g.worst_return_m = std::max(g.worst_return_m, lowest - floor);
    }
  return g;
}

/// Every walk, slow walk and run of the manifest, parsed on its subject's skeleton (each
/// ASF parsed once).
std::vector<std::pair<test::ManifestRow, MotionClip>> periodic_trials() {
  std::map<std::string, AsfSkeleton> asfs;
  std::vector<std::pair<test::ManifestRow, MotionClip>> out;
  for (const auto& row : test::manifest()) {
    if (row.label != "walk" && row.label != "slow walk" && row.label != "run") continue;
    const auto path = test::trial_path(row.file.substr(0, row.file.find('.')));
    auto it = asfs.find(row.subject);
    if (it == asfs.end()) it = asfs.emplace(row.subject, parse_asf(default_asf_for(path))).first;
    out.emplace_back(row, parse_amc(path, it->second));
  }
  return out;
}

TEST(CmuKinematics, BonesKeepTheirLengthInEveryFrame) {
  PHASECAST_REQUIRE_DATA();
  for (const auto& [row, clip] : periodic_trials()) {
    const Skeleton& s = *clip.skeleton;
    double worst = 0;
    for (const auto& frame : positions(clip))
      for (int j = 1; j < s.joint_count(); ++j) {
        const auto& joint = s.joints[static_cast<size_t>(j)];
        const double length = (frame.col(j) - frame.col(joint.parent)).norm();
        worst = std::max(worst, std::abs(length - joint.offset_m.norm()));
      }
    EXPECT_LT(worst, 1e-9) << row.file << ": a bone changed length by " << worst << " m";
  }
}

TEST(CmuKinematics, HeadIsAHumanHeightAboveTheFeetInTheZeroPose) {
  PHASECAST_REQUIRE_DATA();
  for (const auto& row : test::manifest()) {
    if (row.file.find(".asf") == std::string::npos) continue;
    const Skeleton s = skeleton_from_asf(parse_asf(test::cmu_dir() / row.subject / row.file));
    SkeletonPose pose(s);
    forward_kinematics(s, s.rest_values, pose);
    double lowest_foot = 1e9;
    for (const char* foot : {"lfoot", "rfoot", "ltoes", "rtoes", "ltoes_end", "rtoes_end"})
      lowest_foot = std::min(lowest_foot, pose.positions_m(1, s.find_joint(foot)));
    const double height = pose.positions_m(1, s.find_joint("head_end")) - lowest_foot;
    std::cout << row.file << ": head end " << height << " m above the lowest foot point\n";
    EXPECT_GT(height, 1.40) << row.file;
    EXPECT_LT(height, 1.75) << row.file;
  }
}

TEST(CmuKinematics, WalksAndRunsHaveHumanSpeedsAndPlantedFeet) {
  PHASECAST_REQUIRE_DATA();
  for (const auto& [row, clip] : periodic_trials()) {
    const Gait g = gait_of(clip, row.label == "run" ? 1.0 : 1.5);
    std::cout << row.file << " (" << row.label << "): root " << g.root_speed_m_s << " m/s, stance toe slides "
              << g.stance_slide_m_s << " m/s, feet back within " << g.worst_return_m << " m of the floor\n";
    if (row.label == "run") {
      EXPECT_GT(g.root_speed_m_s, 2.5) << row.file;
      EXPECT_LT(g.root_speed_m_s, 3.7) << row.file;
    } else if (row.label == "walk") {
      EXPECT_GT(g.root_speed_m_s, 0.8) << row.file;
      EXPECT_LT(g.root_speed_m_s, 1.8) << row.file;
    }
    // 0.02-0.08 m/s on walks, 0.12-0.22 on runs; the bone rotations multiplied in the other
    // order (R_d1 R_d2 R_d3) slide the planted foot 0.09-0.31 m/s on walks, 0.70-0.84 on runs.
    EXPECT_LT(g.stance_slide_m_s, row.label == "run" ? 0.30 : 0.10) << row.file << ": the foot on the floor slides";
    EXPECT_LT(g.worst_return_m, 0.08) << row.file << ": a foot stays off the floor for a whole cycle";
  }
}

// The root's forward axis is learned per subject from their walks and runs; every trial
// then reads as a person going forwards at a human speed, upright, at hip height.
TEST(CmuKinematics, RootMotionReadsAsWalkingForwardsUpright) {
  PHASECAST_REQUIRE_DATA();
  const auto trials = periodic_trials();
  std::map<std::string, std::vector<TimedFrames>> by_subject;
  for (const auto& [row, clip] : trials) by_subject[row.subject].push_back({skeleton_frames(clip), clip.rate_hz});
  std::map<std::string, RootFrame> frames_of;
  for (const auto& [row, clip] : trials)
    if (!frames_of.count(row.subject))
      frames_of[row.subject] = learn_root_frame(*clip.skeleton, by_subject[row.subject]);
  for (const auto& [row, clip] : trials) {
    const Eigen::MatrixXd m = root_motion(*clip.skeleton, frames_of[row.subject], skeleton_frames(clip), clip.rate_hz);
    const Eigen::VectorXd mean = m.colwise().mean().transpose();
    const Eigen::VectorXd sd = ((m.rowwise() - mean.transpose()).array().square().colwise().mean()).sqrt().transpose();
    std::cout << row.file << " (" << row.label << "): forward " << mean(1) << " m/s, lateral " << mean(2)
              << ", yaw rate " << mean(3) << " deg/s, height " << mean(4) << " m, pitch " << mean(5) << " +- " << sd(5)
              << ", roll " << mean(6) << " +- " << sd(6) << " deg\n";
    EXPECT_GT(mean(1), row.label == "run" ? 2.3 : 0.6) << row.file << ": not going forwards";
    EXPECT_LT(std::abs(mean(2)), 0.15 * mean(1)) << row.file << ": going sideways";
    EXPECT_GT(mean(4), 0.75) << row.file;
    EXPECT_LT(mean(4), 1.15) << row.file;
    EXPECT_LT(std::abs(mean(5)) + 2.0 * sd(5), 15.0) << row.file << ": not upright";
    EXPECT_LT(std::abs(mean(6)) + 2.0 * sd(6), 15.0) << row.file << ": not upright";
  }
}

TEST(CmuKinematics, BvhExportReadsBackToTheSamePositions) {
  PHASECAST_REQUIRE_DATA();
  for (const std::string trial : {"08_01", "35_20", "02_01", "12_01"}) {
    const auto path = test::trial_path(trial);
    const MotionClip clip = parse_amc(path, parse_asf(default_asf_for(path)));
    std::ostringstream bvh;
    write_bvh(bvh, *clip.skeleton, skeleton_frames(clip), 1 / clip.rate_hz);
    const BvhMotion back = parse_bvh_text(bvh.str(), trial + ".bvh");
    const MotionClip back_clip = motion_clip(back, trial);
    EXPECT_NEAR(back_clip.rate_hz, 120.0, 1e-9);
    const auto a = positions(clip), b = positions(back_clip);
    ASSERT_EQ(a.size(), b.size());
    double worst = 0;
    for (size_t t = 0; t < a.size(); ++t) worst = std::max(worst, (a[t] - b[t]).colwise().norm().maxCoeff());
    EXPECT_LT(worst, 1e-4) << trial << ": a joint moved " << worst * 1000 << " mm through the BVH";
  }
}

}  // namespace
}  // namespace phasecast
