// Run-time properties of the engine: no heap allocation per frame after warm-up in the
// estimator and in forward kinematics (malloc counted, so Eigen's temporaries count too),
// and independent estimators on many threads giving the same results as one thread.
#include <gtest/gtest.h>

#include <thread>

#include "malloc_counting.h"
#include "model_fixture.h"
#include "phasecast/estimator.h"
#include "phasecast/estimator/root_tracker.h"
#include "phasecast/reference_angles.h"
#include "phasecast/skeleton.h"
#include "skeletons.h"

namespace phasecast {
namespace {

using test::kTwoPi;

TEST(SkeletonRuntime, ForwardKinematicsAndItsJacobianAllocateNothing) {
  ASSERT_TRUE(test::counting_works());
  Skeleton s;
  s.name = "chain";
  for (int j = 0; j < 20; ++j) {
    std::string name = "j";  // not "j" + to_string: GCC 12 warns of a false overlap (-Wrestrict)
    name += std::to_string(j);
    test::add_joint(s, name, j - 1, {0.1, 0.02, 0.0}, {"rz", "rx", "ry"});
  }
  s = test::finished(s);
  SkeletonPose pose(s);
  Eigen::MatrixXd dx_dv(3 * s.joint_count(), s.channel_count());
  Eigen::VectorXd values = Eigen::VectorXd::LinSpaced(s.channel_count(), -40.0, 40.0);
  const long before = test::allocations();
  for (int frame = 0; frame < 100; ++frame) {
    values.array() += 0.5;
    forward_kinematics(s, values, pose);
    position_jacobian(s, pose, dx_dv);
  }
  EXPECT_EQ(test::allocations() - before, 0) << "heap allocations in 100 frames of forward kinematics and Jacobian";
  EXPECT_GT(pose.positions_m.col(19).norm(), 0.1);
  // A BVH model's angle conversion on the daemon's per-frame path, too.
  Eigen::MatrixXd frames = Eigen::MatrixXd::Constant(10, s.channel_count(), 80.0);
  const Skeleton referenced = with_mean_references(s, frames);
  std::vector<std::string> layout;
  for (const auto& c : referenced.channels) layout.push_back(c.name);
  const ReferenceAngles angles(referenced, layout);
  ASSERT_EQ(angles.joints(), 20);
  const long before_angles = test::allocations();
  for (int frame = 0; frame < 100; ++frame) {
    values.array() += 0.5;
    angles.from_file(values);
    angles.to_file(values);
  }
  EXPECT_EQ(test::allocations() - before_angles, 0) << "heap allocations in 100 frames of angle conversion";
}

std::vector<Eigen::VectorXd> stream(const Model& m, const Eigen::VectorXd& w, double omega, int frames) {
  std::vector<Eigen::VectorXd> out;
  for (int k = 0; k < frames; ++k) out.push_back(m.mean(0.7 + omega * k / 60.0, w));
  return out;
}

TEST(RootRuntime, TheRootTrackerAllocatesNothingPerFrame) {
  ASSERT_TRUE(test::counting_works());
  RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
  RootForecast forecast;
  RootPose pose;
  tracker.observe(0.0, pose, 0.0, 6.0);
  tracker.forecast(0.0, 6.0, 30, 1.0 / 60.0, forecast);  // sizes the forecast
  const long before = test::allocations();
  for (int frame = 1; frame <= 100; ++frame) {
    pose.position_m.z() += 0.02;
    tracker.observe(frame / 60.0, pose, 0.1 * frame, 6.0);
    tracker.forecast(0.1 * frame, 6.0, 30, 1.0 / 60.0, forecast);
  }
  EXPECT_EQ(test::allocations() - before, 0) << "heap allocations in 100 frames of root tracking and forecasts";
  EXPECT_NEAR(tracker.offsets()(0), 1.2 - 1.5, 0.2);
}

TEST(EstimatorRuntime, NoAllocationPerFrameAfterWarmUp) {
  ASSERT_TRUE(test::counting_works());
  const auto model = test::synthetic_model();
  const auto table = std::make_shared<const BasisTable>(*model);
  Estimator est(model, table);
  const auto frames = stream(*model, model->training[0].style, kTwoPi / 1.0, 300);
  Forecast f;
  for (int k = 0; k < 60; ++k) {
    est.update(k / 60.0, frames[static_cast<size_t>(k)]);
    est.forecast(30, 1 / 60.0, f);
  }
  const long before = test::allocations();
  for (int k = 60; k < 300; ++k) {
    est.update(k / 60.0, frames[static_cast<size_t>(k)]);
    est.forecast(30, 1 / 60.0, f);
  }
  EXPECT_EQ(test::allocations() - before, 0) << "heap allocations in 240 update + forecast calls";
}

TEST(EstimatorRuntime, ManyEstimatorsOnManyThreadsMatchOneThread) {
  const auto model = test::synthetic_model();
  const auto table = std::make_shared<const BasisTable>(*model);
  constexpr int kStreams = 8;
  std::vector<std::vector<Eigen::VectorXd>> inputs;
  for (int s = 0; s < kStreams; ++s)
    inputs.push_back(stream(*model, model->training[static_cast<size_t>(s % 6)].style, kTwoPi / (0.75 + 0.05 * s), 200));
  auto run = [&](int s) {
    Estimator est(model, table);
    Forecast f;
    for (int k = 0; k < 200; ++k) est.update(k / 60.0, inputs[static_cast<size_t>(s)][static_cast<size_t>(k)]);
    est.forecast(30, 1 / 60.0, f);
    return Eigen::MatrixXf(f.mean);
  };
  std::vector<Eigen::MatrixXf> sequential, parallel(kStreams);
  for (int s = 0; s < kStreams; ++s) sequential.push_back(run(s));
  std::vector<std::thread> threads;
  for (int s = 0; s < kStreams; ++s) threads.emplace_back([&, s] { parallel[static_cast<size_t>(s)] = run(s); });
  for (auto& t : threads) t.join();
  for (int s = 0; s < kStreams; ++s) EXPECT_EQ(parallel[static_cast<size_t>(s)], sequential[static_cast<size_t>(s)]) << s;
}

}  // namespace
}  // namespace phasecast
