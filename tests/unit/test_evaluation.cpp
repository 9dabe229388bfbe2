#include <gtest/gtest.h>

#include <cmath>

#include "model_fixture.h"
#include "phasecast/error.h"
#include "phasecast/evaluation.h"
#include "skeletons.h"

namespace phasecast {
namespace {

using test::kTwoPi;

Segment generated(const std::shared_ptr<const Model>& m, const std::string& name, const Eigen::VectorXd& w,
                  double period_s, double seconds) {
  Segment s{name, Eigen::MatrixXd(static_cast<Eigen::Index>(seconds * 60), m->channel_count()), {}};
  for (Eigen::Index t = 0; t < s.frames.rows(); ++t) s.frames.row(t) = m->mean(kTwoPi * t / (60 * period_s), w).transpose();
  return s;
}

TEST(Evaluation, ScoresTheRightFramesAndComputesTheBaselinesExactly) {
  const auto model = test::synthetic_model();
  const auto seg = generated(model, "a", model->training[0].style, 1.0, 2.0);  // 120 frames
  const EvalResult r = evaluate_online(model, {seg}, EstimatorConfig{});
  ASSERT_EQ(r.segments.size(), 1u);
  const SegmentResult& s = r.segments[0];
  EXPECT_EQ(r.steps, 30);
  EXPECT_EQ(s.frames, 120);
  EXPECT_EQ(s.scored, 120 - 12 - 30) << "from 0.2 s to the last frame whose horizon fits";
  // Zero velocity at step k, recomputed by hand.
  double sse = 0;
  for (int t = 12; t < 90; ++t) sse += (seg.frames.row(t + 30) - seg.frames.row(t)).squaredNorm();
  EXPECT_NEAR(s.baselines.at("zero_velocity").rmse_all(30), std::sqrt(sse / (78.0 * model->channel_count())), 1e-9);
  // A noise-free stream from the model itself is forecast far better than zero velocity.
  EXPECT_LT(s.model.rmse_all(30), 0.2 * s.baselines.at("zero_velocity").rmse_all(30));
  // Per frame at the horizon: the stated spread and the share of channels inside +-2 std.
  ASSERT_EQ(s.horizon_sd_rms.size(), static_cast<size_t>(s.scored));
  ASSERT_EQ(s.horizon_coverage.size(), static_cast<size_t>(s.scored));
  {  // The band's coverage, recomputed from an estimator fed the same frames: over every
     // step and channel, and per frame at the horizon (with the stated spread there).
    Estimator est(model, std::make_shared<const BasisTable>(*model), EstimatorConfig{});
    Forecast f;
    double covered = 0;
    for (int t = 0; t < 90; ++t) {
      est.update(t / 60.0, seg.frames.row(t).transpose());
      if (t < 12) continue;
      est.forecast(30, 1.0 / 60.0, f);
      for (int k = 1; k <= 30; ++k)
        for (Eigen::Index d = 0; d < model->channel_count(); ++d)
          covered += std::abs(f.mean(d, k - 1) - seg.frames(t + k, d)) <= 2.0 * f.std(d, k - 1) ? 1 : 0;
      const Eigen::ArrayXd sd = f.std.col(29).cast<double>().array();
      const Eigen::ArrayXd miss = (f.mean.col(29).cast<double>() - seg.frames.row(t + 30).transpose()).array().abs();
      const auto i = static_cast<size_t>(t - 12);
      EXPECT_NEAR(s.horizon_sd_rms[i], std::sqrt(sd.square().mean()), 1e-9) << t;
      EXPECT_DOUBLE_EQ(s.horizon_coverage[i], static_cast<double>((miss <= 2.0 * sd).count()) / model->channel_count())
          << t;
    }
    EXPECT_DOUBLE_EQ(s.coverage_2std, covered / (78.0 * 30 * model->channel_count()));
    // A noise-free stream from the model: what the band misses is the filter's lock-in in
    // the first second, which no noise estimate covers (measured: 0.87 here, 0.94 over 6 s).
    EXPECT_GT(s.coverage_2std, 0.8);
  }
  EXPECT_EQ(r.overall.scored, s.scored);
  EXPECT_NEAR(r.overall.model.mean_rmse_all(), s.model.mean_rmse_all(), 1e-12);
  // The per-channel errors at the horizon add up to the horizon's RMSE over the channels.
  ASSERT_EQ(s.channel_sse.size(), model->channel_count());
  EXPECT_NEAR(std::sqrt(s.channel_sse.sum() / (s.scored * static_cast<double>(model->channel_count()))),
              s.model.rmse_all(30), 1e-9);
  EXPECT_NEAR(r.overall.channel_sse.sum(), s.channel_sse.sum(), 1e-9);
}

/// The synthetic model on a skeleton (a root, and the four bones its channels turn) with a
/// root model of its own: 1.2 m/s ahead (+Z), 0.9 m high. What the tracker does with it
/// does not matter here, only that the 3D forecast is scored.
std::shared_ptr<const Model> synthetic_model_on_a_skeleton() {
  auto m = std::make_shared<Model>(*test::synthetic_model());
  m->skeleton = test::synthetic_skeleton();
  RootModel r;
  const Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(m->phases, kRootMotionChannels);
  Eigen::MatrixXd shared = zero;
  shared.col(0).setConstant(1.2);
  shared.col(3).setConstant(0.9);
  r.bases = {shared, zero, zero};
  r.noise_var = (Eigen::VectorXd(kRootMotionChannels) << 0.01, 0.01, 100.0, 1e-4, 1.0, 1.0).finished();
  m->root_motion = r;
  return m;
}

TEST(Evaluation, TheRigidBaselinesCarryTheRootOnAtItsMeanVelocityOverTheLastSecond) {
  // A root that climbs a ramp (0.1 m/s up, 1.2 m/s ahead) and bobs 3 cm twice a cycle.
  const auto model = synthetic_model_on_a_skeleton();
  Segment seg = generated(model, "ramp", model->training[0].style, 1.0, 3.0);  // 180 frames at 60 Hz
  const Eigen::Index T = seg.frames.rows();
  seg.root_poses.resize(T, 12);
  std::vector<Eigen::Vector3d> root(static_cast<size_t>(T));
  for (Eigen::Index t = 0; t < T; ++t) {
    const double time = static_cast<double>(t) / 60.0;
    root[static_cast<size_t>(t)] = {0.0, 0.9 + 0.1 * time + 0.03 * std::cos(2.0 * kTwoPi * time), 1.2 * time};
    seg.root_poses.row(t) << root[static_cast<size_t>(t)].transpose(), 1, 0, 0, 0, 1, 0, 0, 0, 1;
  }
  const EvalResult r = evaluate_online(model, {seg}, EstimatorConfig{});
  const SegmentResult& s = r.segments[0];
  ASSERT_FALSE(s.body.empty());
  for (const char* name : kBodyPredictors) EXPECT_TRUE(s.body.contains(name)) << name;
  // By hand, over the scored frames (from 0.2 s): the mean velocity over the last second,
  // or as much of it as there is; the floor's baseline holds the height.
  double miss_m = 0.0, floor_miss_m = 0.0;
  for (Eigen::Index t = 12; t + 30 < T; ++t) {
    const Eigen::Index W = std::min<Eigen::Index>(60, t);
    const Eigen::Vector3d now = root[static_cast<size_t>(t)], then = root[static_cast<size_t>(t + 30)];
    const Eigen::Vector3d velocity = (now - root[static_cast<size_t>(t - W)]) / static_cast<double>(W);
    miss_m += (then - now - 30.0 * velocity).norm();
    floor_miss_m += (then - now - 30.0 * Eigen::Vector3d(velocity.x(), 0.0, velocity.z())).norm();
  }
  const double n = static_cast<double>(T - 30 - 12);
  EXPECT_NEAR(s.body.at("constant_root_velocity").root_mm(30), 1e3 * miss_m / n, 1e-6);
  EXPECT_NEAR(s.body.at("floor_root_velocity").root_mm(30), 1e3 * floor_miss_m / n, 1e-6);
  // Holding the height misses the climb: 5 cm over 0.5 s.
  EXPECT_GT(s.body.at("floor_root_velocity").root_mm(30), s.body.at("constant_root_velocity").root_mm(30) + 20.0);
}

TEST(Evaluation, SegmentsArePlayedBackToBackAndPooled) {
  const auto model = test::synthetic_model();
  const auto a = generated(model, "walk", model->training[0].style, 1.05, 2.0);
  const auto b = generated(model, "run", model->training[4].style, 0.7, 1.5);
  const EvalResult r = evaluate_online(model, {a, b}, EstimatorConfig{});
  ASSERT_EQ(r.segments.size(), 2u);
  EXPECT_EQ(r.overall.scored, r.segments[0].scored + r.segments[1].scored);
  const double pooled = std::sqrt((r.segments[0].model.sse_all(29) + r.segments[1].model.sse_all(29)) /
                                  (r.overall.scored * static_cast<double>(model->channel_count())));
  EXPECT_NEAR(r.overall.model.rmse_all(30), pooled, 1e-12);
  EXPECT_NEAR(r.overall.channel_sse.sum(), r.segments[0].channel_sse.sum() + r.segments[1].channel_sse.sum(), 1e-9);
  EXPECT_LT(r.segments[1].model.rmse_all(30), 0.4 * r.segments[1].baselines.at("zero_velocity").rmse_all(30));
}

TEST(Evaluation, FeedsAtTheStreamRateAndScoresOnTheModelsGrid) {
  // The same 2 s walk fed at 30 and at 120 frames per second: forecasts keep the model's
  // 1/60 s step and are scored where a fed frame falls on the model's grid, against the
  // 60 Hz truth (all of the 30 Hz frames, every other 120 Hz one).
  const auto model = test::synthetic_model();
  Segment seg = generated(model, "a", model->training[0].style, 1.0, 2.0);  // 120 frames at 60 Hz
  auto at_rate = [&](double hz) {
    Segment s = seg;
    s.feed.resize(static_cast<Eigen::Index>(2.0 * hz), model->channel_count());
    for (Eigen::Index j = 0; j < s.feed.rows(); ++j)
      s.feed.row(j) = model->mean(kTwoPi * static_cast<double>(j) / hz, model->training[0].style).transpose();
    EvalOptions opt;
    opt.stream_rate_hz = hz;
    return evaluate_online(model, {s}, EstimatorConfig{}, opt);
  };
  const EvalResult at60 = evaluate_online(model, {seg}, EstimatorConfig{});
  const EvalResult slow = at_rate(30.0), fast = at_rate(120.0);
  EXPECT_EQ(fast.segments[0].scored, at60.segments[0].scored) << "each 60 Hz frame has a 120 Hz one on it";
  EXPECT_EQ(slow.segments[0].scored, (at60.segments[0].scored + 1) / 2) << "every other 60 Hz frame is fed";
  // Zero velocity at 30 Hz, by hand: the fed frames on the grid are the even 60 Hz ones.
  double sse = 0;
  int n = 0;
  for (int t = 12; t < 90; t += 2, ++n) sse += (seg.frames.row(t + 30) - seg.frames.row(t)).squaredNorm();
  EXPECT_NEAR(slow.segments[0].baselines.at("zero_velocity").rmse_all(30),
              std::sqrt(sse / (n * static_cast<double>(model->channel_count()))), 1e-9);
  for (const EvalResult* r : {&slow, &fast})
    EXPECT_LT(r->segments[0].model.rmse_all(30), 0.2 * r->segments[0].baselines.at("zero_velocity").rmse_all(30))
        << "a noise-free stream of the model is forecast at any frame rate";
  Segment empty = seg;
  EvalOptions opt;
  opt.stream_rate_hz = 120.0;
  EXPECT_THROW(evaluate_online(model, {empty}, EstimatorConfig{}, opt), Error) << "no frames at the stream rate";
}

TEST(Evaluation, HindsightBoundsKnowThePersonsCycleButNotTheSpeedAhead) {
  // The bounds read each segment's own mean cycle at the filter's phases. A person with a
  // shape of their own (10 deg of second harmonic on every channel, which no style makes):
  // at the phase the filter reached, their cycle is known from the first frame, far
  // better than the model, which must learn it. A stream of the model whose speed steps
  // up halfway (period 1.0 -> 0.85 s, the phase continuous): at the phase the filter
  // forecast, the bound pays for the speed it did not see coming; at a constant speed the
  // two agree.
  const auto model = test::synthetic_model();
  const Eigen::VectorXd& w = model->training[0].style;
  auto stream = [&](const std::vector<double>& periods_s, double seconds_each, double harmonic_deg) {
    const auto per = static_cast<Eigen::Index>(seconds_each * 60);
    Segment s{"person", Eigen::MatrixXd(static_cast<Eigen::Index>(periods_s.size()) * per, model->channel_count()), {}};
    double phi = 0.0;
    for (Eigen::Index t = 0; t < s.frames.rows(); ++t) {
      s.frames.row(t) = (model->mean(phi, w).array() + harmonic_deg * std::sin(2.0 * phi + 1.0)).transpose();
      phi += kTwoPi / (60.0 * periods_s[static_cast<size_t>(t / per)]);
    }
    return s;
  };
  EvalOptions opt;
  opt.hindsight_bounds = true;
  auto bound = [](const EvalResult& r, const char* name) { return r.segments[0].bounds.at(name).rmse_all(30); };
  const EvalResult own = evaluate_online(model, {stream({1.0}, 4.0, 10.0)}, EstimatorConfig{}, opt);
  ASSERT_EQ(own.segments[0].bounds.size(), 3u);
  EXPECT_EQ(own.segments[0].bounds.at("own_cycle_reached_phase").frames, own.segments[0].scored);
  EXPECT_LT(bound(own, "own_cycle_reached_phase"), 1.0) << "the person's own cycle at the filter's phase";
  EXPECT_LT(bound(own, "own_cycle_reached_phase"), 0.5 * own.segments[0].model.rmse_all(30))
      << "the model has to learn the shape first";
  EXPECT_NEAR(own.overall.bounds.at("own_cycle_reached_phase").rmse_all(30), bound(own, "own_cycle_reached_phase"),
              1e-12);
  EXPECT_LT(bound(own, "own_other_cycles_reached_phase"), 0.25 * own.segments[0].model.rmse_all(30))
      << "every cycle the same: the others tell it (1.18 deg against 6.14; the filter's phase errors of its first "
         "second are no longer read back to themselves)";

  const EvalResult steady = evaluate_online(model, {stream({1.0}, 4.0, 0.0)}, EstimatorConfig{}, opt);
  const EvalResult stepped = evaluate_online(model, {stream({1.0, 0.85}, 2.0, 0.0)}, EstimatorConfig{}, opt);
  EXPECT_LT(bound(steady, "own_cycle_forecast_phase"), bound(steady, "own_cycle_reached_phase") + 0.2)
      << "at a constant speed the forecast phase is the reached one";
  EXPECT_GT(bound(stepped, "own_cycle_forecast_phase"), 2.0 * bound(stepped, "own_cycle_reached_phase"))
      << "the speed step is not in the phase forecast half a second before it";

  opt.stream_rate_hz = 120.0;
  Segment fed = stream({1.0}, 2.0, 0.0);
  fed.feed = fed.frames;
  EXPECT_THROW(evaluate_online(model, {fed}, EstimatorConfig{}, opt), Error) << "only at the model's rate";
  EXPECT_TRUE(evaluate_online(model, {stream({1.0}, 2.0, 0.0)}, EstimatorConfig{}).segments[0].bounds.empty())
      << "only when asked for";
}

TEST(Evaluation, TheOtherCyclesBoundDoesNotReadACycleBackToItself) {
  // Four cycles of the model's pose (1 s each), the third with 10 deg of second harmonic
  // on one channel that the others lack (one channel, so that the filter's phase, which
  // both bounds read, stays the same). From all frames, the mean cycle holds a quarter
  // of it (7.5 deg missed in the third cycle, 2.5 in the others); from the other cycles,
  // none of it for the third (10 deg) and a third for the rest (3.3 deg): on that
  // channel, RMS over the scored targets (0.7-4 s) sqrt((7.07^2 + 2.3 x 2.36^2) / 3.3) =
  // 4.36 deg against sqrt((5.30^2 + 2.3 x 1.77^2) / 3.3) = 3.27 deg.
  const auto model = test::synthetic_model();
  const Eigen::VectorXd& w = model->training[0].style;
  Segment s{"changing", Eigen::MatrixXd(240, model->channel_count()), {}};
  for (Eigen::Index t = 0; t < s.frames.rows(); ++t) {
    const double phi = kTwoPi * static_cast<double>(t) / 60.0;
    s.frames.row(t) = model->mean(phi, w).transpose();
    if (t / 60 == 2) s.frames(t, 0) += 10.0 * std::sin(2.0 * phi);
  }
  EvalOptions opt;
  opt.hindsight_bounds = true;
  const EvalResult r = evaluate_online(model, {s}, EstimatorConfig{}, opt);
  const double channels = std::sqrt(static_cast<double>(model->channel_count()));  // RMS over them
  const double all = r.segments[0].bounds.at("own_cycle_reached_phase").rmse_all(30) * channels;
  const double others = r.segments[0].bounds.at("own_other_cycles_reached_phase").rmse_all(30) * channels;
  EXPECT_NEAR(all, 3.27, 0.3);  // 3.46: the filter's phase errors and the bins' smoothing on top
  EXPECT_NEAR(others, 4.36, 0.3);  // 4.46
  EXPECT_EQ(r.segments[0].bounds.at("own_other_cycles_reached_phase").frames, r.segments[0].scored);
}

TEST(Evaluation, BodyMaskLeavesOutHandsFingersAndThumbs) {
  const auto mask = body_channel_mask({"rhand.rx", "rfingers.rx", "lthumb.rz", "rwrist.ry", "lfemur.rx"});
  EXPECT_EQ(mask, (std::vector<bool>{false, false, false, true, true}));
}

}  // namespace
}  // namespace phasecast
