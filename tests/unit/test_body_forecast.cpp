// Joint positions from forecast angles and a root trajectory: placed where forward
// kinematics of the whole skeleton puts them, with a std that sampling confirms.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "phasecast/body_forecast.h"
#include "phasecast/error.h"
#include "phasecast/root_motion.h"
#include "skeletons.h"

namespace phasecast::body_forecast_test {
namespace {

constexpr double kPi = std::numbers::pi;

/// A root (position, then yaw about Y and pitch about its own Z) facing its +X, with a
/// two-joint leg and an arm: the model moves the hip, knee and shoulder.
std::shared_ptr<const Skeleton> walker() {
  Skeleton s;
  s.name = "walker";
  test::add_joint(s, "root", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "ry", "rz"});
  test::add_joint(s, "hip", 0, {0, -0.1, 0.1}, {"rz", "rx"});
  test::add_joint(s, "knee", 1, {0, -0.45, 0}, {"rz"});
  test::add_joint(s, "knee_end", 2, {0, -0.45, 0}, {});
  test::add_joint(s, "shoulder", 0, {0, 0.5, -0.2}, {"rx", "rz"});
  test::add_joint(s, "shoulder_end", 4, {0, -0.6, 0}, {});
  return std::make_shared<const Skeleton>(test::finished(s));
}

/// The model's side of it: its channels, its skeleton and its root's axes (no bases: the
/// body forecast reads none).
Model walker_model() {
  Model m;
  m.channels = {"hip.rz", "hip.rx", "knee.rz", "shoulder.rx", "shoulder.rz"};
  m.skeleton = walker();
  RootModel r;
  r.frame.joint = 0;
  r.frame.forward_local = Eigen::Vector3d::UnitX();
  r.frame.lateral_local = -Eigen::Vector3d::UnitZ();  // u x f for f = +X, u = +Y
  m.root_motion = r;
  return m;
}

/// The root's pose for whole-skeleton FK of the root channels (tx ty tz ry rz).
RootPose root_pose_of(const Skeleton& s, const Eigen::VectorXd& values) {
  SkeletonPose pose(s);
  forward_kinematics(s, values, pose);
  return {pose.positions_m.col(0), pose.orientations[0]};
}

TEST(BodyForecast, APlacedFrameIsWhereTheWholeSkeletonsKinematicsPutsIt) {
  const Model model = walker_model();
  BodyForecaster body(model);
  ASSERT_EQ(body.joints(), 6);
  EXPECT_EQ(body.joint_names()[2], "knee");
  const Skeleton& s = *model.skeleton;
  Eigen::VectorXd values(s.channel_count());
  values << 1.5, 0.95, -2.0, 130.0, 8.0, 20.0, -5.0, 35.0, -15.0, 10.0;  // root, hip, knee, shoulder
  SkeletonPose whole(s);
  forward_kinematics(s, values, whole);
  const Eigen::VectorXd angles = values.tail(5);
  Eigen::Matrix3Xd placed;
  body.place(angles, root_pose_of(s, values), placed);
  // Single-precision sines: within 1e-7 of a bone length.
  EXPECT_LT((placed - whole.positions_m).cwiseAbs().maxCoeff(), 1e-7) << placed << "\nvs\n" << whole.positions_m;
}

TEST(BodyForecast, TheRootOrientationOfAHeadingAndTiltGivesThemBack) {
  RootFrame frame;
  frame.forward_local = Eigen::Vector3d(1, 0, 1).normalized();  // a root pointing anywhere in its own frame
  frame.lateral_local = Eigen::Vector3d(-1, 0, 1).normalized();
  for (const double psi : {-3.0, -1.0, 0.0, 0.4, 2.9})
    for (const double pitch : {-20.0, 0.0, 7.5})
      for (const double roll : {-10.0, 0.0, 4.0}) {
        const Eigen::Matrix3d W = root_orientation(frame, psi, pitch, roll);
        EXPECT_LT((W.transpose() * W - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
        EXPECT_NEAR(root_heading_rad(frame, W), psi, 1e-12);
        EXPECT_NEAR(std::asin((W * frame.forward_local).y()) * 180.0 / kPi, pitch, 1e-10);
        EXPECT_NEAR(std::asin((W * frame.lateral_local).y()) * 180.0 / kPi, roll, 1e-10);
      }
  try {
    root_orientation(frame, 0.0, 95.0, 0.0);
    FAIL() << "a pitch of 95 deg was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pitch 95"), std::string::npos) << e.what();
  }
}

/// A root forecast of N steps along +Z at 1.2 m/s, turning at 30 deg/s, with spreads.
RootForecast straight_root(int N, double dt) {
  RootForecast r;
  r.resize(N);
  for (int k = 0; k < N; ++k) {
    r.position_m.col(k) = Eigen::Vector3d(0.0, 0.95, 1.2 * (k + 1) * dt);
    r.heading_rad(k) = (k + 1) * dt * 30.0 * kPi / 180.0;
    r.channels.col(k).setZero();
    r.channels(4, k) = 3.0;   // pitch
    r.channels(5, k) = -2.0;  // roll
    r.position_sd_m(k) = 0.01 * (k + 1);
    r.heading_sd_rad(k) = 0.02 * (k + 1);
    r.height_sd_m(k) = 0.015;
  }
  return r;
}

TEST(BodyForecast, EachStepPlacesTheForecastAnglesAtTheForecastRoot) {
  const Model model = walker_model();
  BodyForecaster body(model);
  const int N = 4;
  Forecast angles;
  angles.mean.resize(5, N);
  angles.std.setConstant(5, N, 2.0f);
  for (int k = 0; k < N; ++k) angles.mean.col(k) << 10.0f * k, -5.0f, 20.0f + k, 30.0f, -10.0f;
  const RootForecast root = straight_root(N, 0.1);
  BodyForecast out;
  body.forecast(angles, root, out);
  ASSERT_EQ(out.position_m.rows(), 18);
  ASSERT_EQ(out.position_m.cols(), N);
  for (int k = 0; k < N; ++k) {
    const RootPose pose{root.position_m.col(k), root_orientation(model.root_motion->frame, root.heading_rad(k), 3.0, -2.0)};
    Eigen::Matrix3Xd placed;
    body.place(angles.mean.col(k).cast<double>(), pose, placed);
    for (int p = 0; p < body.joints(); ++p)
      EXPECT_LT((out.position_m.block<3, 1>(3 * p, k).cast<double>() - placed.col(p)).norm(), 1e-6) << "step " << k;
    EXPECT_GT(out.position_sd_m.col(k).minCoeff(), 0.0f);
  }
}

TEST(BodyForecast, TheFrameItselfIsPlacedBesideTheStepsInASpareLaneOrOnItsOwn) {
  const Model model = walker_model();
  BodyForecaster body(model);
  NowFrame now;
  now.angles_deg.resize(5);
  now.angles_deg << 12.0f, -4.0f, 25.0f, std::numeric_limits<float>::quiet_NaN(), -10.0f;  // one not sent: at rest
  now.pose = {Eigen::Vector3d(2.0, 0.97, -1.0), Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY()).toRotationMatrix()};
  Eigen::Matrix3Xd expected;
  body.place(now.angles_deg.cast<double>(), now.pose, expected);
  for (const int N : {4, 8, 11}) {  // a spare lane, none (every lane a step's), one in the second batch
    Forecast angles;
    angles.mean.setConstant(5, N, 15.0f);
    angles.std.setConstant(5, N, 2.0f);
    const RootForecast root = straight_root(N, 0.1);
    BodyForecast with, without;
    body.forecast(angles, root, with, &now);
    body.forecast(angles, root, without);
    ASSERT_EQ(with.now_m.cols(), body.joints()) << "N = " << N;
    EXPECT_LT((with.now_m.cast<double>() - expected).cwiseAbs().maxCoeff(), 1e-6) << "N = " << N;
    EXPECT_EQ(with.position_m, without.position_m) << "the steps are the same beside it, N = " << N;
    EXPECT_EQ(with.position_sd_m, without.position_sd_m) << "N = " << N;
  }
}

TEST(BodyForecast, WithoutAPoseNowIsTheRootForecastsStepZero) {
  const Model model = walker_model();
  const BodyForecaster body(model);
  RootForecast root = straight_root(3, 0.1);
  root.now_position_m = Eigen::Vector3d(0.0, 0.93, 0.0);  // the origin on the floor, at its height
  root.now_heading_rad = 0.4;
  root.now_channels.setZero();
  root.now_channels(4) = 3.0, root.now_channels(5) = 80.0;  // pitch, and a roll beyond the clamp
  const RootPose pose = body.pose_now(root);
  EXPECT_EQ(pose.position_m, root.now_position_m);
  const Eigen::Matrix3d W = root_orientation(model.root_motion->frame, 0.4, 3.0, 45.0);
  EXPECT_LT((pose.orientation - W).cwiseAbs().maxCoeff(), 1e-12) << "the tilt clamped as the steps' are";
}

TEST(BodyForecast, TheStatedStdIsTheSpreadOfSampledAnglesAndRoots) {
  const Model model = walker_model();
  BodyForecaster body(model);
  Forecast angles;
  angles.mean.resize(5, 1);
  angles.mean << 15.0f, -5.0f, 25.0f, 30.0f, -10.0f;
  angles.std.resize(5, 1);
  angles.std << 3.0f, 2.0f, 4.0f, 5.0f, 1.0f;
  const RootForecast root = straight_root(1, 0.5);
  BodyForecast out;
  body.forecast(angles, root, out);
  // Sample the inputs as (4) takes them: independent angles, heading and floor position.
  std::mt19937 rng(7);
  std::normal_distribution<double> z;
  const int samples = 20000;
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(18, 1), sum2 = sum;
  Eigen::Matrix3Xd placed;
  for (int i = 0; i < samples; ++i) {
    Eigen::VectorXd a = angles.mean.col(0).cast<double>();
    for (int d = 0; d < 5; ++d) a(d) += angles.std(d, 0) * z(rng);
    const double psi = root.heading_rad(0) + root.heading_sd_rad(0) * z(rng);
    RootPose pose{root.position_m.col(0), root_orientation(model.root_motion->frame, psi, 3.0, -2.0)};
    pose.position_m += Eigen::Vector3d(root.position_sd_m(0) * z(rng), root.height_sd_m(0) * z(rng),
                                       root.position_sd_m(0) * z(rng));
    body.place(a, pose, placed);
    const Eigen::Map<const Eigen::VectorXd> flat(placed.data(), 18);
    sum += flat;
    sum2 += flat.array().square().matrix();
  }
  const Eigen::ArrayXd mean = sum.array() / samples;
  const Eigen::ArrayXd sampled = (sum2.array() / samples - mean.square()).sqrt();
  for (int r = 0; r < 18; ++r)
    EXPECT_NEAR(out.position_sd_m(r, 0), sampled(r), 0.05 * sampled(r) + 1e-4)
        << "joint " << body.joint_names()[static_cast<size_t>(r / 3)] << " axis " << r % 3;
}

/// The walker with turned joint axes (C of ASF) and a forearm that slides along its x.
Model sliding_walker_model() {
  Skeleton s;
  s.name = "sliding walker";
  const Eigen::Matrix3d turned = Eigen::AngleAxisd(0.6, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  test::add_joint(s, "root", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "ry", "rz"});
  test::add_joint(s, "hip", 0, {0, -0.1, 0.1}, {"rz", "rx"}, turned);
  test::add_joint(s, "knee", 1, {0, -0.45, 0}, {"rz"}, turned.transpose());
  test::add_joint(s, "knee_end", 2, {0, -0.45, 0}, {});
  test::add_joint(s, "shoulder", 0, {0, 0.5, -0.2}, {"rx", "rz"});
  test::add_joint(s, "forearm", 4, {0, -0.3, 0}, {"tx", "ry"}, turned);
  test::add_joint(s, "forearm_end", 5, {0, -0.3, 0}, {});
  Model m = walker_model();
  m.channels = {"hip.rz", "hip.rx", "knee.rz", "shoulder.rx", "shoulder.rz", "forearm.tx", "forearm.ry"};
  m.skeleton = std::make_shared<const Skeleton>(test::finished(s));
  return m;
}

TEST(BodyForecast, EveryStepOfEveryLaneBatchHasTheFiniteDifferenceStd) {
  const Model model = sliding_walker_model();
  BodyForecaster body(model);
  const int N = 19, D = 7, P = body.joints();  // two full batches of 8 steps and a part
  Forecast angles;
  angles.mean.resize(D, N);
  angles.std.resize(D, N);
  for (int k = 0; k < N; ++k) {
    angles.mean.col(k) << 10.0f + 3.0f * k, -5.0f, 20.0f + k, 30.0f - 2.0f * k, -10.0f, 0.05f * k, 15.0f;
    angles.std.col(k) << 1.0f + 0.1f * k, 2.0f, 0.5f, 3.0f, 1.5f, 0.01f, 2.5f;
  }
  const RootForecast root = straight_root(N, 0.05);
  BodyForecast out;
  body.forecast(angles, root, out);
  const RootFrame& frame = model.root_motion->frame;
  auto place = [&](const Eigen::VectorXd& a, double psi, int k) {
    Eigen::Matrix3Xd x;
    body.place(a, {root.position_m.col(k), root_orientation(frame, psi, 3.0, -2.0)}, x);
    return x;
  };
  for (int k = 0; k < N; ++k) {
    const Eigen::VectorXd a = angles.mean.col(k).cast<double>();
    const Eigen::Matrix3Xd x = place(a, root.heading_rad(k), k);
    // (4) term by term, each Jacobian column by central differences.
    Eigen::Matrix3Xd var = Eigen::Matrix3Xd::Zero(3, P);
    for (int d = 0; d < D; ++d) {
      const double h = d == 5 ? 1e-3 : 0.05;  // m for the slide, degrees for the rest
      Eigen::VectorXd up = a, down = a;
      up(d) += h, down(d) -= h;
      const Eigen::Matrix3Xd J = (place(up, root.heading_rad(k), k) - place(down, root.heading_rad(k), k)) / (2 * h);
      var += (J * angles.std(d, k)).array().square().matrix();
    }
    const double dpsi = 1e-3;
    const Eigen::Matrix3Xd J_psi = (place(a, root.heading_rad(k) + dpsi, k) - place(a, root.heading_rad(k) - dpsi, k)) / (2 * dpsi);
    var += (J_psi * root.heading_sd_rad(k)).array().square().matrix();
    var.row(0).array() += root.position_sd_m(k) * root.position_sd_m(k);
    var.row(2).array() += root.position_sd_m(k) * root.position_sd_m(k);
    var.row(1).array() += root.height_sd_m(k) * root.height_sd_m(k);
    for (int p = 0; p < P; ++p)
      for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(out.position_m(3 * p + i, k), x(i, p), 1e-6) << "step " << k << " joint " << p << " axis " << i;
        EXPECT_NEAR(out.position_sd_m(3 * p + i, k), std::sqrt(var(i, p)), 2e-3 * std::sqrt(var(i, p)) + 2e-5)
            << "step " << k << " joint " << body.joint_names()[static_cast<size_t>(p)] << " axis " << i;
      }
  }
}

TEST(BodyForecast, AModelOrSkeletonThatCannotGivePositionsIsNamed) {
  Model bare = walker_model();
  bare.root_motion.reset();
  EXPECT_NE(BodyForecaster::unavailable_because(bare).find("no root motion"), std::string::npos);
  EXPECT_THROW(BodyForecaster{bare}, Error);
  bare.skeleton.reset();
  EXPECT_NE(BodyForecaster::unavailable_because(bare).find("no skeleton"), std::string::npos);
  Skeleton other;
  other.name = "armless";
  test::add_joint(other, "root", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "ry", "rz"});
  test::add_joint(other, "hip", 0, {0, -0.1, 0.1}, {"rz", "rx"});
  test::add_joint(other, "knee", 1, {0, -0.45, 0}, {"rz"});
  try {
    BodyForecaster body(walker_model(), std::make_shared<const Skeleton>(test::finished(other)));
    FAIL() << "a skeleton without the shoulder was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("armless has no channel 'shoulder.rx'"), std::string::npos) << e.what();
  }
}

TEST(BodyForecast, AJointWhereItsParentOrASiblingAlwaysIsIsOnePoint) {
  // As in an ASF skeleton: a hip joint starting at the root, two collar bones and a neck
  // starting where the chest ends; a slider at the root's place that a channel moves.
  Skeleton s;
  s.name = "collared";
  test::add_joint(s, "root", -1, Eigen::Vector3d::Zero(), {"tx", "ty", "tz", "ry", "rz"});
  test::add_joint(s, "hipjoint", 0, Eigen::Vector3d::Zero(), {});
  test::add_joint(s, "hip", 1, {0, -0.1, 0.1}, {"rz", "rx"});
  test::add_joint(s, "hip_end", 2, {0, -0.9, 0}, {});
  test::add_joint(s, "chest", 0, {0, 0.3, 0}, {});
  test::add_joint(s, "neck", 4, {0, 0.2, 0}, {"rx"});
  test::add_joint(s, "lcollar", 4, {0, 0.2, 0}, {"rz"});
  test::add_joint(s, "arm", 6, {0.2, 0, 0}, {});  // lcollar's end: its own point
  test::add_joint(s, "rcollar", 4, {0, 0.2, 0}, {"rz"});
  test::add_joint(s, "slider", 0, Eigen::Vector3d::Zero(), {"tx"});
  Model m = walker_model();
  m.channels = {"hip.rz", "hip.rx", "neck.rx", "lcollar.rz", "rcollar.rz", "slider.tx"};
  m.skeleton = std::make_shared<const Skeleton>(test::finished(s));
  BodyForecaster body(m);
  std::vector<std::string> points;
  for (const int p : body.distinct_joints()) points.push_back(body.joint_names()[static_cast<size_t>(p)]);
  EXPECT_EQ(points, (std::vector<std::string>{"root", "hip", "hip_end", "chest", "neck", "arm", "slider"}));
  // Whatever the angles, each joint left out is placed where a counted one is.
  Eigen::VectorXd angles(6);
  angles << 20.0, -35.0, 10.0, 40.0, -25.0, 0.0;
  Eigen::Matrix3Xd placed;
  body.place(angles, RootPose{}, placed);
  const auto at = [&](int p) { return placed.col(p); };
  EXPECT_LT((at(1) - at(0)).norm(), 1e-12) << "the hip joint at the root";
  EXPECT_LT((at(6) - at(5)).norm(), 1e-6) << "the collars where the neck starts";
  EXPECT_LT((at(8) - at(5)).norm(), 1e-6);
  EXPECT_GT((at(7) - at(5)).norm(), 0.1) << "the arm, where the collar turned it";
}

TEST(BodyForecast, StepsOfAnotherCountThanTheRootsAreRefused) {
  const Model model = walker_model();
  BodyForecaster body(model);
  Forecast angles;
  angles.mean.setZero(5, 3);
  angles.std.setOnes(5, 3);
  BodyForecast out;
  EXPECT_THROW(body.forecast(angles, straight_root(2, 0.1), out), Error);
}

}  // namespace
}  // namespace phasecast::body_forecast_test
