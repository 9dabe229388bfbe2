// Run-time properties of the estimator: no heap allocation per frame after warm-up
// (malloc counted, so Eigen's temporaries count too),
// and independent estimators on many threads giving the same results as one thread.
#include <gtest/gtest.h>

#include <thread>

#include "malloc_counting.h"
#include "model_fixture.h"
#include "phasecast/estimator.h"

namespace phasecast {
namespace {

using test::kTwoPi;

std::vector<Eigen::VectorXd> stream(const Model& m, const Eigen::VectorXd& w, double omega, int frames) {
  std::vector<Eigen::VectorXd> out;
  for (int k = 0; k < frames; ++k) out.push_back(m.mean(0.7 + omega * k / 60.0, w));
  return out;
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
