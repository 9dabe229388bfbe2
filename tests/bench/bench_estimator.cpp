// Google Benchmark: the per-frame cost of the estimator (update + forecast), one core.
// Run a Release build: build/tests/bench/phasecast_bench
#include <benchmark/benchmark.h>

#include <map>

#include <filesystem>

#include "phasecast/body_forecast.h"
#include "phasecast/estimator.h"
#include "phasecast/offline.h"
#include "phasecast/training.h"
#include "synthetic.h"

namespace {

using namespace phasecast;

/// A model with J styles, C phases and the CMU channel count (D = 56), trained on
/// synthetic trials: the per-frame cost depends on the shapes, not on the data.
std::shared_ptr<const Model> model_for(int J, int C) {
  static std::map<std::pair<int, int>, std::shared_ptr<const Model>> cache;
  auto& m = cache[{J, C}];
  if (!m) {
    std::vector<MotionClip> clips;
    for (int s = 0; s < J + 2; ++s) {
      Eigen::VectorXd w = Eigen::VectorXd::Zero(4);
      w(0) = 1.0;
      w(1 + s % 3) = 0.3 + 0.1 * s;
      clips.push_back(test::make_clip(std::string(1, 's').append(std::to_string(s)), w,
                                      0.7 + 0.1 * s, 0.4 * s, 3.0, 56, 120.0, 0.3,
                                      static_cast<unsigned>(s + 1)));
    }
    TrainOptions o;
    o.styles = J;
    o.phases = C;
    o.map_iterations = 30;
    m = std::make_shared<const Model>(train_model(clips, o));
  }
  return m;
}

/// Frames of exactly 10 one-second cycles, so that cycling through them is seamless.
Eigen::MatrixXd stream(const Model& m) {
  Eigen::MatrixXd y(m.channel_count(), 600);
  for (int k = 0; k < 600; ++k) y.col(k) = m.mean(test::kTwoPi * k / 60.0, m.training[0].style);
  return y;
}

void BM_UpdateAndForecast(benchmark::State& state) {
  const int J = static_cast<int>(state.range(0)), C = static_cast<int>(state.range(1));
  const int steps = static_cast<int>(state.range(2));
  const auto model = model_for(J, C);
  const auto table = std::make_shared<const BasisTable>(*model);
  Estimator est(model, table);
  const Eigen::MatrixXd y = stream(*model);
  Forecast f;
  long k = 0;
  for (int warm = 0; warm < 120; ++warm, ++k) est.update(k / 60.0, y.col(k % 600));
  long restarts = 0;  // a re-initialisation costs about 1 ms: the figure is per frame only if none
  for (auto _ : state) {
    restarts += est.update(k / 60.0, y.col(k % 600)).initialised ? 1 : 0;
    est.forecast(steps, 1.0 / 60.0, f);
    benchmark::DoNotOptimize(f.mean.data());
    ++k;
  }
  state.counters["restarts"] = static_cast<double>(restarts);
  state.SetItemsProcessed(state.iterations());
  state.SetLabel("J=" + std::to_string(J) + " C=" + std::to_string(C) +
                 " D=56 steps=" + std::to_string(steps));
}
BENCHMARK(BM_UpdateAndForecast)
    ->Args({4, 64, 30})
    ->Args({2, 64, 30})
    ->Args({4, 128, 30})
    ->Unit(benchmark::kMicrosecond);

/// The shipped model (J = 4, C = 64, the CMU skeleton of 38 joints, root motion) on its
/// own mean cycle, walking ahead at 1.4 m/s: update with the root pose, then the angles,
/// the root and every joint's position with their std over `steps` steps, and every
/// joint now (the daemon's `position_now`).
void BM_UpdateAndForecast3D(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  const auto model =
      std::make_shared<const Model>(load_model(std::filesystem::path(PHASECAST_SOURCE_DIR) / "config/default.pcm"));
  const auto table = std::make_shared<const BasisTable>(*model);
  Estimator est(model, table);
  BodyForecaster body(*model);
  const Eigen::MatrixXd y = stream(*model);
  Forecast f;
  RootForecast root;
  BodyForecast positions;
  NowFrame now;
  long k = 0;
  auto pose_at = [&](long frame) {
    RootPose p;
    p.position_m = Eigen::Vector3d(0.0, 0.95, 1.4 * static_cast<double>(frame) / 60.0);
    return p;
  };
  for (int warm = 0; warm < 120; ++warm, ++k) {
    const RootPose p = pose_at(k);
    est.update(k / 60.0, y.col(k % 600), &p);
  }
  for (auto _ : state) {
    const RootPose p = pose_at(k);
    est.update(k / 60.0, y.col(k % 600), &p);
    est.forecast(steps, 1.0 / 60.0, f);
    est.forecast_root(steps, 1.0 / 60.0, root);
    now.angles_deg = y.col(k % 600).cast<float>();
    now.pose = p;
    body.forecast(f, root, positions, &now);
    benchmark::DoNotOptimize(positions.position_m.data());
    benchmark::DoNotOptimize(positions.now_m.data());
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel("J=4 C=64 D=" + std::to_string(model->channel_count()) + " joints=" + std::to_string(body.joints()) +
                 " steps=" + std::to_string(steps));
}
BENCHMARK(BM_UpdateAndForecast3D)->Arg(30)->Arg(5)->Unit(benchmark::kMicrosecond);

void BM_UpdateOnly(benchmark::State& state) {
  const auto model = model_for(4, 64);
  const auto table = std::make_shared<const BasisTable>(*model);
  Estimator est(model, table);
  const Eigen::MatrixXd y = stream(*model);
  long k = 0;
  for (auto _ : state) {
    est.update(k / 60.0, y.col(k % 600));
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_UpdateOnly)->Unit(benchmark::kMicrosecond);

void BM_OfflineEm2s(benchmark::State& state) {
  const auto model = model_for(4, 64);
  const BasisTable table(*model);
  const Eigen::MatrixXd clip = stream(*model).leftCols(120).transpose();  // 2 s at 60 Hz, T x D
  const EstimatorConfig cfg;
  int iterations = 0;
  for (auto _ : state) {
    const OfflineFit fit = fit_offline(model, table, clip, 60.0, cfg);
    iterations = fit.iterations;
    benchmark::DoNotOptimize(fit.phase);
  }
  state.SetLabel("J=4 C=64 D=56, 120 frames, " + std::to_string(iterations) + " EM iterations");
}
BENCHMARK(BM_OfflineEm2s)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
