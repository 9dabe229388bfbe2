#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "model_fixture.h"
#include "phasecast/error.h"
#include "phasecast/estimator.h"

namespace phasecast {
namespace {

using test::kTwoPi;

/// A stream from the model itself: y(t) = M(phi(t)) w + noise, phi(t) = phi0 + omega t.
struct Generator {
  std::shared_ptr<const Model> model;
  Eigen::VectorXd style;
  double omega, phi0, noise_deg;
  std::mt19937 rng{9};
  double phase(double t) const { return phi0 + omega * t; }
  Eigen::VectorXd frame(double t) {
    std::normal_distribution<double> n(0.0, noise_deg);
    Eigen::VectorXd y = model->mean(phase(t), style);
    for (Eigen::Index d = 0; d < y.size(); ++d) y(d) += n(rng);
    return y;
  }
};

using test::phase_error;

class EstimatorTest : public ::testing::Test {
 protected:
  std::shared_ptr<const Model> model = test::synthetic_model();
  std::shared_ptr<const BasisTable> table = std::make_shared<const BasisTable>(*model);
  Estimator make(const EstimatorConfig& c = {}) { return Estimator(model, table, c); }
  static constexpr double dt = 1.0 / 60.0;
};

TEST_F(EstimatorTest, RecoversPhaseSpeedAndStyleOfAGeneratedStream) {
  Generator gen{model, model->training[2].style, kTwoPi / 1.1, 2.0, 0.5};
  Estimator est = make();
  for (int k = 0; k < 120; ++k) est.update(k * dt, gen.frame(k * dt));
  const double t = 119 * dt;
  EXPECT_LT(phase_error(est.phase(), gen.phase(t)), 0.05);
  EXPECT_NEAR(est.omega(), gen.omega, 0.05 * gen.omega);
  EXPECT_EQ(est.status(), TrackStatus::kTracking);
  // The fitted pose matches the clean one (offsets and style together).
  Forecast f;
  est.forecast(30, dt, f);
  double se = 0;
  for (int k = 1; k <= 30; ++k)
    se += (f.mean.col(k - 1).cast<double>() - model->mean(gen.phase(t + k * dt), gen.style))
              .squaredNorm();
  EXPECT_LT(std::sqrt(se / (30.0 * model->channel_count())), 1.0) << "0.5 s forecast RMSE, degrees";
  EXPECT_LT((est.style() - gen.style).norm() / gen.style.norm(), 0.15);
}

// The per-frame kernels run over the channels in vector-width blocks; at 13 channels
// (neither the CMU set's 56 nor the fixture's 12, both multiples of 4) every remainder
// path is taken (under the sanitizers in the suite's Debug build: no read or write past
// a channel array) and the estimator must track as it does on the fixture. That the
// remainders are summed exactly is Kernel.LanesDotIsTheDotProductAtEveryLength's.
TEST(EstimatorChannelCount, TracksWithAChannelCountOffTheVectorWidth) {
  constexpr int D = 13;
  std::vector<MotionClip> clips;
  const auto styles = test::training_styles();
  const double periods[] = {1.05, 0.95, 1.2, 0.75, 0.7, 0.88};
  for (size_t s = 0; s < styles.size(); ++s)
    clips.push_back(test::make_clip(std::string(1, 'c').append(std::to_string(s)), styles[s], periods[s], 0.5 * s, 3.0,
                                    D, 120.0, 0.3, static_cast<unsigned>(s + 1)));
  TrainOptions o;
  o.styles = 2;
  o.phases = 32;
  o.map_iterations = 50;
  const auto model = std::make_shared<const Model>(train_model(clips, o));
  ASSERT_EQ(model->channel_count(), D);
  Generator gen{model, model->training[2].style, kTwoPi / 1.1, 2.0, 0.5};
  Estimator est(model, std::make_shared<const BasisTable>(*model));
  for (int k = 0; k < 120; ++k) est.update(k / 60.0, gen.frame(k / 60.0));
  const double t = 119 / 60.0;
  EXPECT_LT(phase_error(est.phase(), gen.phase(t)), 0.05);
  EXPECT_NEAR(est.omega(), gen.omega, 0.05 * gen.omega);
  Forecast f;
  est.forecast(30, 1.0 / 60.0, f);
  double se = 0;
  for (int k = 1; k <= 30; ++k)
    se += (f.mean.col(k - 1).cast<double>() - model->mean(gen.phase(t + k / 60.0), gen.style)).squaredNorm();
  EXPECT_LT(std::sqrt(se / (30.0 * D)), 1.0) << "0.5 s forecast RMSE, degrees";
  EXPECT_LT((est.style() - gen.style).norm() / gen.style.norm(), 0.15);
}

TEST_F(EstimatorTest, AChannelConstantInTrainingDoesNotOutweighTheOthers) {
  // CMU's clavicle ry and rz never move in training: their R is 1e-28 deg^2. Floored at
  // r_min_deg^2 such a channel weighs like any quiet one. Unfloored (r_min_deg 1e-15) it
  // weighed 1e28 times the others, and a stream where it moves by noise alone was tracked
  // on that channel: 3 s in, the phase 2.8 rad off and omega 2.6 rad/s for 6.3.
  auto quiet = std::make_shared<Model>(*model);
  quiet->r_deg2(0) = 1e-28;
  const auto quiet_table = std::make_shared<const BasisTable>(*quiet);
  Generator gen{quiet, quiet->training[1].style, kTwoPi / 1.0, 0.7, 0.5};
  Estimator est(quiet, quiet_table);
  for (int k = 0; k < 180; ++k) est.update(k * dt, gen.frame(k * dt));
  EXPECT_LT(phase_error(est.phase(), gen.phase(179 * dt)), 0.05) << "rad";
  EXPECT_NEAR(est.omega(), gen.omega, 0.05 * gen.omega);
}

TEST_F(EstimatorTest, OffsetsAndStyleAreSolvedTogether) {
  // Every training style, with 10 deg offsets on a third of the channels. The offsets'
  // sums hold the first frames, read when the style was still the training mean; solved
  // jointly with the style they are read with the current style, so after 2 s the
  // offsets are within 0.25 deg RMS and the style within 1.5 %. Fitted frame by frame
  // on y - M w_then they kept the style's early error: up to 0.55 deg and 2.7 %.
  for (std::size_t s = 0; s < model->training.size(); ++s) {
    Generator gen{model, model->training[s].style, kTwoPi / 1.0, 0.3, 0.3};
    Estimator est = make();
    Eigen::VectorXd truth = Eigen::VectorXd::Zero(model->channel_count());
    for (Eigen::Index d = 0; d < truth.size(); d += 3) truth(d) = 10.0;
    for (int k = 0; k < 120; ++k) est.update(k * dt, gen.frame(k * dt) + truth);
    EXPECT_LT((est.offset() - truth).norm() / std::sqrt(static_cast<double>(truth.size())), 0.25)
        << "deg RMS, style " << s;
    EXPECT_LT((est.style() - gen.style).norm() / gen.style.norm(), 0.015) << "style " << s;
  }
}

TEST_F(EstimatorTest, ReconvergesAfterASuddenStyleAndSpeedSwitch) {
  Generator walk{model, model->training[0].style, kTwoPi / 1.05, 0.3, 0.5};
  Generator run{model, model->training[4].style, kTwoPi / 0.7, 4.0, 0.5};
  Estimator est = make();
  bool changed = false;
  for (int k = 0; k < 120; ++k) est.update(k * dt, walk.frame(k * dt));
  for (int k = 120; k < 210; ++k) changed |= est.update(k * dt, run.frame(k * dt)).change;
  EXPECT_TRUE(changed) << "the change detector fires";
  const double t = 209 * dt;  // 1.5 s after the switch
  EXPECT_LT(phase_error(est.phase(), run.phase(t)), 0.1);
  EXPECT_NEAR(est.omega(), run.omega, 0.08 * run.omega);
}

TEST_F(EstimatorTest, TracksWithHalfTheChannelsMissingAndFramesDropped) {
  Generator gen{model, model->training[1].style, kTwoPi / 0.95, 1.0, 0.5};
  Estimator est = make();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.003, 0.003);
  double t = 0;
  for (int k = 0; k < 200; ++k) {
    t += (k % 3 == 2 ? 2 : 1) * dt + jitter(rng);  // every third frame lost, timing jitter
    Eigen::VectorXd y = gen.frame(t);
    for (Eigen::Index d = (k % 2); d < y.size(); d += 2)
      y(d) = std::numeric_limits<double>::quiet_NaN();
    const UpdateResult r = est.update(t, y);
    EXPECT_EQ(r.observed, model->channel_count() / 2);
  }
  EXPECT_LT(phase_error(est.phase(), gen.phase(t)), 0.06);
  EXPECT_NEAR(est.omega(), gen.omega, 0.05 * gen.omega);
}

TEST_F(EstimatorTest, CycleMemoryCountsVisitsNotFrames) {
  // The same person filmed at 30 and at 120 frames per second: after one cycle every bin
  // has had one visit, and with a prior of one cycle its weight is 1 / 2 at either rate.
  // (Counted in frames it was 0.65 at 30 fps and 0.88 at 120.)
  Generator gen{model, model->training[2].style, kTwoPi / 1.0, 0.4, 0.0};
  auto weights_after = [&](double fps) {
    EstimatorConfig c;
    c.cycle_memory.prior_cycles = 1.0;
    Estimator est = make(c);
    for (int k = 0; k <= static_cast<int>(0.9 * fps); ++k) est.update(k / fps, gen.frame(k / fps));
    // Phases 0.85-1.6 rad behind: passed once (the stream began at 0.4 rad, 5.65 rad ago)
    // and left (the two bins around the phase, 0.79 rad, are the visit still going on).
    std::vector<double> w;
    for (double back = 0.85; back < 1.6; back += 0.1)
      w.push_back(est.cycle_memory().cell(est.phase() - back).trust(0));
    return w;
  };
  const auto slow = weights_after(30.0), fast = weights_after(120.0);
  for (size_t i = 0; i < slow.size(); ++i) {
    EXPECT_NEAR(slow[i], 0.5, 0.08) << "30 fps, " << 0.85 + 0.1 * i << " rad behind";
    EXPECT_NEAR(fast[i], 0.5, 0.08) << "120 fps, " << 0.85 + 0.1 * i << " rad behind";
  }
}

TEST_F(EstimatorTest, LearnsAsFastInSecondsAtAnyFrameRate) {
  // A person whose channel 0 sits 6 deg off the model: the offset learned after 0.3 s is
  // the same at 30, 60 and 120 frames per second (the statistics count frames at the
  // model's rate). Counted per frame, the prior (then 30 pseudo-frames) weighed 1 s at
  // 30 fps and 0.25 s at 120: 1.8 and 4.8 deg against 3.2 at 60.
  Generator gen{model, model->training[1].style, kTwoPi / 1.0, 0.4, 0.0};
  auto offset_after = [&](double fps) {
    EstimatorConfig c;
    c.carry.enabled = c.cycle_memory.enabled = false;
    Estimator est = make(c);
    for (int k = 0; k <= static_cast<int>(0.3 * fps); ++k) {
      Eigen::VectorXd y = gen.frame(k / fps);
      y(0) += 6.0;
      est.update(k / fps, y);
    }
    return est.offset()(0);
  };
  const double at60 = offset_after(60.0);
  EXPECT_GT(at60, 1.0) << "the offset is being learned";
  EXPECT_NEAR(offset_after(30.0), at60, 0.15 * at60);
  EXPECT_NEAR(offset_after(120.0), at60, 0.15 * at60);
}

TEST_F(EstimatorTest, CarriesTheResidualByTimeNotByFrame) {
  // A slow error the model cannot explain (a common drift with a 0.3 s correlation time)
  // is carried into the forecast by the regression on the stream's own residuals. The
  // carry 0.25 s ahead, relative to the one a step ahead, must not depend on the frame
  // rate: at 120 fps a 0.25 s step is 30 frames of lag, not 15. The carry is the forecast
  // with it minus the forecast of a twin without it (it does not feed back into the state).
  // Read by frame, the ratio was 0.71 at 120 fps against 0.42 at 60.
  auto carry_ratio = [&](double fps) {
    Generator gen{model, model->training[1].style, kTwoPi / 1.0, 0.4, 0.2};
    EstimatorConfig with, without;
    // Only the filter, the style and the carry: a common drift is then the model's error
    // (offsets would take it), and one of 3 deg must not read as a change of motion.
    with.cycle_memory.enabled = with.em.offsets = with.hold.enabled = with.change.enabled = with.relock = false;
    without = with;
    without.carry.enabled = false;
    Estimator a = make(with), b = make(without);
    std::mt19937 rng(5);
    std::normal_distribution<double> n(0.0, 1.0);
    const double keep = std::exp(-1.0 / (0.3 * fps)), kick = std::sqrt(1.0 - keep * keep) * 3.0;
    double drift = 0.0, near = 0.0, cross = 0.0;  // pooled over forecasts: |c_1|^2, c_15 . c_1
    Forecast fa, fb;
    for (int k = 0; k < static_cast<int>(12.0 * fps); ++k) {
      drift = keep * drift + kick * n(rng);
      const Eigen::VectorXd y = (gen.frame(k / fps).array() + drift).matrix();
      a.update(k / fps, y);
      b.update(k / fps, y);
      if (k < static_cast<int>(4.0 * fps) || k % 5 != 0) continue;
      a.forecast(15, dt, fa);
      b.forecast(15, dt, fb);
      const Eigen::VectorXf c1 = fa.mean.col(0) - fb.mean.col(0), c15 = fa.mean.col(14) - fb.mean.col(14);
      near += c1.squaredNorm();
      cross += c15.dot(c1);
    }
    return cross / near;
  };
  const double at60 = carry_ratio(60.0), at120 = carry_ratio(120.0), at30 = carry_ratio(30.0);
  EXPECT_GT(at60, 0.2) << "a slow error is carried";
  EXPECT_LT(at60, 0.9) << "and fades with the lag";
  EXPECT_NEAR(at120, at60, 0.1);
  EXPECT_NEAR(at30, at60, 0.1);
}

TEST_F(EstimatorTest, LocksWithinASecondOnAShapeNoStyleCanMake) {
  // A 4 deg 3rd-harmonic wobble the styles cannot express, and a first frame that puts
  // the phase 0.37 rad out at the training's mean speed (7.05 rad/s, the truth 6.28).
  // Robust weights judged against R alone took the channels that showed the error for
  // outliers: the speed fell to 5.0 and the phase was 0.55 rad out at 1 s, right only
  // after 3.5 s. Judged against the frame's own spread they lock within a second.
  Generator gen{model, model->training[2].style, kTwoPi / 1.0, 0.4, 0.3};
  Estimator est = make();
  double worst_phase = 0.0, worst_omega = 0.0;
  for (int k = 0; k < 120; ++k) {
    const double t = k * dt;
    Eigen::VectorXd y = gen.frame(t);
    for (Eigen::Index d = 0; d < y.size(); ++d) y(d) += 4.0 * std::sin(3.0 * gen.phase(t) + 0.7 * d);
    est.update(t, y);
    if (t < 1.0) continue;
    worst_phase = std::max(worst_phase, phase_error(est.phase(), gen.phase(t)));
    worst_omega = std::max(worst_omega, std::abs(est.omega() - gen.omega));
  }
  EXPECT_LT(worst_phase, 0.15) << "rad, 1-2 s";
  EXPECT_LT(worst_omega, 0.05 * gen.omega) << "rad/s, 1-2 s";
}

TEST_F(EstimatorTest, CycleMemoryLearnsAPersonalShapeNoStyleCanMake) {
  // A person whose every cycle carries a 3rd-harmonic wobble (4 deg) that the two
  // synthetic styles cannot express; channel 3 is seen only every third frame.
  Generator gen{model, model->training[2].style, kTwoPi / 1.0, 0.4, 0.3};
  auto wobble = [&](double t) {
    Eigen::VectorXd p(model->channel_count());
    for (Eigen::Index d = 0; d < p.size(); ++d) p(d) = 4.0 * std::sin(3.0 * gen.phase(t) + 0.7 * d);
    return p;
  };
  auto forecast_rmse = [&](bool memory, double* channel3_rmse) {
    EstimatorConfig c;
    c.cycle_memory.enabled = memory;
    c.carry.enabled = false;  // the memory alone
    Estimator est = make(c);
    gen.rng.seed(9);
    Forecast f;
    double se = 0, se3 = 0;
    int forecasts = 0;
    for (int k = 0; k < 360; ++k) {  // 6 s; forecasts of the last second scored
      const double t = k * dt;
      Eigen::VectorXd y = gen.frame(t) + wobble(t);
      if (k % 3 != 0) y(3) = std::numeric_limits<double>::quiet_NaN();
      est.update(t, y);
      if (k < 300 || k % 5 != 0) continue;
      est.forecast(30, dt, f);
      ++forecasts;
      for (int s = 1; s <= 30; ++s) {
        const Eigen::VectorXd truth =
            model->mean(gen.phase(t + s * dt), gen.style) + wobble(t + s * dt);
        const Eigen::VectorXd err = f.mean.col(s - 1).cast<double>() - truth;
        se += err.squaredNorm();
        se3 += err(3) * err(3);
      }
    }
    *channel3_rmse = std::sqrt(se3 / (30.0 * forecasts));
    return std::sqrt(se / (30.0 * forecasts * model->channel_count()));
  };
  double ch3_with = 0, ch3_without = 0;
  const double with = forecast_rmse(true, &ch3_with);
  const double without = forecast_rmse(false, &ch3_without);
  // What is left is mostly phase: the wobble shakes the filter's phase by +-0.03 rad
  // within each cycle, which no output-side term can undo over a 0.5 s horizon.
  EXPECT_LT(with, 0.75 * without) << "forecast RMSE over 0.5 s with the memory " << with
                                  << " deg, without " << without;
  EXPECT_LT(with, 2.5);
  // Its bins fill three times slower, so they pull less (g = N / (N + prior)).
  EXPECT_LT(ch3_with, 0.85 * ch3_without)
      << "a sparsely observed channel is learned too, not pulled to 0: " << ch3_with
      << " deg with the memory, " << ch3_without << " without";
}

TEST_F(EstimatorTest, TheForecastsSpreadFollowsItsOwnErrorOnceTheMemoryKnowsThePerson) {
  // A person with a 4 deg wobble no style can make, and 1 deg of noise. Until the memory
  // has their cycle the forecast is the model's pose and misses by the wobble; once it
  // has it, by little more than the noise. The stated spread must follow the misses down.
  // With the filter's R (model-only innovations, forecast_r_s = 0) it stayed wide: the
  // band covered 100 % of the last 3 s, and 54 % of the first second.
  Generator gen{model, model->training[2].style, kTwoPi / 1.0, 0.4, 1.0};
  Eigen::MatrixXd y(model->channel_count(), 480);  // 8 s
  for (int k = 0; k < y.cols(); ++k) {
    const double t = k * dt;
    y.col(k) = gen.frame(t);
    for (Eigen::Index d = 0; d < y.rows(); ++d) y(d, k) += 4.0 * std::sin(3.0 * gen.phase(t) + 0.7 * d);
  }
  struct Band {
    double coverage, sd_rms, err_rms;  // over every step; the last two at 0.5 s, degrees
  };
  auto band = [&](double forecast_r_s, double from_s, double to_s, double shrink = EstimatorConfig{}.unseen_shrink) {
    EstimatorConfig c;
    c.forecast_r_s = forecast_r_s;
    c.unseen_shrink = shrink;
    Estimator est = make(c);
    Forecast f;
    double in = 0, n = 0, var = 0, se = 0, frames = 0;
    for (int k = 0; k + 30 < y.cols(); ++k) {
      est.update(k * dt, y.col(k));
      if (k * dt < from_s || k * dt >= to_s) continue;
      est.forecast(30, dt, f);
      frames += 1;
      for (int s = 0; s < 30; ++s)
        for (Eigen::Index d = 0; d < y.rows(); ++d) {
          const double e = f.mean(d, s) - y(d, k + s + 1);
          in += std::abs(e) <= 2.0 * f.std(d, s) ? 1 : 0;
          n += 1;
          if (s == 29) var += f.std(d, s) * f.std(d, s), se += e * e;
        }
    }
    const double cells = frames * static_cast<double>(y.rows());
    return Band{in / n, std::sqrt(var / cells), std::sqrt(se / cells)};
  };
  const Band early = band(0.5, 0.2, 1.0), late = band(0.5, 5.0, 8.0);
  const Band early_filter_r = band(0.0, 0.2, 1.0), late_filter_r = band(0.0, 5.0, 8.0);
  EXPECT_LT(late.err_rms, 0.6 * early.err_rms) << "deg at 0.5 s: the memory has learned the wobble";
  EXPECT_LT(late.sd_rms, 0.6 * early.sd_rms) << "deg at 0.5 s: the stated spread came down with the misses";
  EXPECT_NEAR(late.sd_rms, late.err_rms, 0.25 * late.err_rms) << "deg at 0.5 s";
  EXPECT_GT(late.coverage, 0.90);
  EXPECT_LT(late.coverage, 0.98);
  EXPECT_GT(early.coverage, early_filter_r.coverage + 0.15) << "the first second: its own misses, at once";
  // What the spread is made of moves a forecast only through the first cycle's shrinkage
  // (unseen_shrink), which reads it; without that, not at all.
  EXPECT_DOUBLE_EQ(band(0.0, 5.0, 8.0, 0.0).err_rms, band(0.5, 5.0, 8.0, 0.0).err_rms);
  EXPECT_GT(late_filter_r.coverage, 0.98) << "the filter's R: too wide a band once the memory knows the person";
}

TEST_F(EstimatorTest, AnUnseenPhasesMoveIsShrunkByItsSignalToNoiseRatio) {
  // Where the cycle memory has not seen a phase (the first cycle: trust g = 0), the move
  // from the current pose, m = mu - y_t, is taken back by unseen_shrink var / (var + m^2):
  // a move stated with a wide spread is partly no move (on CMU's 39 held-out trials the
  // true 0.5 s move regressed on the forecast one has a median slope of 0.89 in the first
  // 0.5 s, 0.98 from 0.5 to 1 s and 1.01 after; docs/decisions.md). The shrinkage reads the
  // state and never changes it, so an estimator without it, fed the same frames, gives the
  // unshrunk forecast.
  Generator gen{model, model->training[2].style, kTwoPi / 1.0, 0.4, 0.5};
  EstimatorConfig with, without;
  with.unseen_shrink = 0.5;
  without.unseen_shrink = 0.0;
  Estimator a = make(with), b = make(without);
  Forecast fa, fb;
  Eigen::VectorXd y;
  auto feed = [&](int from, int to) {
    for (int k = from; k < to; ++k) {
      y = gen.frame(k * dt);
      a.update(k * dt, y);
      b.update(k * dt, y);
    }
    a.forecast(30, dt, fa);
    b.forecast(30, dt, fb);
  };
  feed(0, 6);  // a tenth of a second: no bin has been left yet, g = 0 everywhere
  double moved = 0.0;
  for (int s = 0; s < 30; ++s)
    for (Eigen::Index d = 0; d < y.size(); ++d) {
      const double m = fb.mean(d, s) - y(d), var = fb.std(d, s) * fb.std(d, s);
      ASSERT_NEAR(fa.mean(d, s), fb.mean(d, s) - 0.5 * m * var / (var + m * m), 1e-3) << "channel " << d << " step " << s;
      ASSERT_FLOAT_EQ(fa.std(d, s), fb.std(d, s)) << "the spread is the same";
      moved = std::max(moved, static_cast<double>(std::abs(fa.mean(d, s) - fb.mean(d, s))));
    }
  EXPECT_GT(moved, 0.2) << "deg: the first forecasts are shrunk (by at most sd / 4: m = sd)";
  feed(6, 300);  // 5 s: the memory trusts every phase (g about 0.9)
  double late = 0.0;
  for (int s = 0; s < 30; ++s)
    for (Eigen::Index d = 0; d < y.size(); ++d) {
      const double m = fb.mean(d, s) - y(d), var = fb.std(d, s) * fb.std(d, s);
      late = std::max(late, std::abs(fa.mean(d, s) - fb.mean(d, s)) / (0.5 * std::abs(m) * var / (var + m * m) + 1e-9));
    }
  EXPECT_LT(late, 0.2) << "once the memory knows the phases, (1 - g) of the first cycle's shrinkage at most";
  y(0) = std::numeric_limits<double>::quiet_NaN();  // a channel this frame does not observe is not shrunk
  a.update(300 * dt, y);
  b.update(300 * dt, y);
  a.forecast(30, dt, fa);
  b.forecast(30, dt, fb);
  EXPECT_FLOAT_EQ(fa.mean(0, 29), fb.mean(0, 29));
}

TEST_F(EstimatorTest, GateRejectsACorruptFrameWithoutMovingThePhase) {
  Generator gen{model, model->training[3].style, kTwoPi / 1.0, 0.5, 0.5};
  Estimator est = make();
  for (int k = 0; k < 90; ++k) est.update(k * dt, gen.frame(k * dt));
  Eigen::VectorXd bad = gen.frame(90 * dt);
  bad.array() += 120.0;
  const Eigen::VectorXd style_before = est.style();
  const UpdateResult r = est.update(90 * dt, bad);
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(est.style(), style_before);
  EXPECT_LT(phase_error(est.phase(), gen.phase(90 * dt)), 0.05) << "prediction only";
  EXPECT_EQ(est.status(), TrackStatus::kLost);
  for (int k = 91; k < 100; ++k) EXPECT_TRUE(est.update(k * dt, gen.frame(k * dt)).accepted);
  EXPECT_LT(phase_error(est.phase(), gen.phase(99 * dt)), 0.05);
}

TEST_F(EstimatorTest, OneFlippedChannelIsNotRememberedByTheCycleMemoryOrTheCarry) {
  // One frame with one channel flipped by 170 deg (a wrapped Euler angle, a marker
  // swap): the robust weights keep it out of the phase and the style, and the memory
  // and the residual carry must not keep it either. One cycle later the forecasts
  // match those of the same stream without the flip.
  const int flipped = 2, at = 150, period = 60;  // frames; 1 s cycle at 60 Hz
  auto run = [&](bool flip) {
    Generator gen{model, model->training[2].style, kTwoPi / 1.0, 0.4, 0.3};
    Estimator est = make();
    Forecast f;
    for (int k = 0; k <= at + period; ++k) {
      Eigen::VectorXd y = gen.frame(k * dt);
      if (flip && k == at) y(flipped) += 170.0;
      est.update(k * dt, y);
    }
    est.forecast(30, dt, f);
    return f;
  };
  const Forecast clean = run(false), hit = run(true);
  const float worst = (hit.mean.row(flipped) - clean.mean.row(flipped)).cwiseAbs().maxCoeff();
  EXPECT_LT(worst, 1.0f) << "deg, channel " << flipped << " one cycle after its flip";
  EXPECT_LT((hit.mean - clean.mean).cwiseAbs().maxCoeff(), 1.0f) << "deg, any channel";
}

TEST_F(EstimatorTest, APersonWhoStopsIsForecastToStayWhereTheyAre) {
  // Walk for 3 s, then stand still at the last pose (0.2 deg of sway) for 3 s. Without
  // the hold fallback the forecasts go on walking; with it they hold the pose within a
  // second or so. While walking it changes nothing.
  const int walk = 180, still = 180;
  auto run = [&](bool hold, std::vector<float>* walking_mean) {
    Generator gen{model, model->training[2].style, kTwoPi / 1.0, 0.6, 0.3};
    std::mt19937 rng(4);
    std::normal_distribution<double> sway(0.0, 0.2);
    EstimatorConfig c;
    c.hold.enabled = hold;
    Estimator est = make(c);
    Forecast f;
    const Eigen::VectorXd pose = model->mean(gen.phase((walk - 1) * dt), gen.style);
    double se = 0.0;
    int scored = 0;
    for (int k = 0; k < walk + still; ++k) {
      Eigen::VectorXd y = k < walk ? gen.frame(k * dt) : pose;
      if (k >= walk)
        for (Eigen::Index d = 0; d < y.size(); ++d) y(d) += sway(rng);
      est.update(k * dt, y);
      est.forecast(30, dt, f);
      if (k == walk - 1) walking_mean->assign(f.mean.data(), f.mean.data() + f.mean.size());
      if (k >= walk + 90) {  // from 1.5 s after the stop: the 0.5 s forecast against the pose
        se +=
            (f.mean.col(29).cast<double>() - pose).squaredNorm() / static_cast<double>(pose.size());
        ++scored;
      }
    }
    return std::sqrt(se / scored);
  };
  std::vector<float> with_walking, without_walking;
  const double with = run(true, &with_walking), without = run(false, &without_walking);
  EXPECT_LT(with, 1.0) << "deg RMS of the 0.5 s forecast of a person standing still";
  // The model alone goes on walking (2.1 deg; its offsets and style absorb part of the
  // stand; 25 deg before they were solved jointly).
  EXPECT_GT(without, 4.0 * with) << "deg, the model alone against the fallback's " << with;
  ASSERT_EQ(with_walking.size(), without_walking.size());
  float walking_difference = 0.0f;
  for (std::size_t i = 0; i < with_walking.size(); ++i)
    walking_difference =
        std::max(walking_difference, std::abs(with_walking[i] - without_walking[i]));
  EXPECT_LT(walking_difference, 0.05f) << "deg: the fallback stays out of a walk";
}

TEST_F(EstimatorTest, MotionThatKeepsReinitialisingIsLost) {
  // Not a periodic motion: every 0.15 s the body jumps to another phase and another
  // style, as in a kick or a cartwheel. The filter keeps re-initialising, and the
  // status says `lost` (a planner should not trust these forecasts), not `warming`.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> phase(0.0, kTwoPi);
  std::uniform_int_distribution<int> style(0, static_cast<int>(model->training.size()) - 1);
  Estimator est = make();
  int lost = 0, scored = 0, reinits = 0;
  double phi = 0.0;
  Eigen::VectorXd w = model->training[0].style;
  for (int k = 0; k < 360; ++k) {
    if (k % 9 == 0) {
      phi = phase(rng);
      w = model->training[static_cast<std::size_t>(style(rng))].style;
    }
    phi += kTwoPi * dt;
    const UpdateResult r = est.update(k * dt, model->mean(phi, w));
    reinits += (r.change || r.relocked) ? 1 : 0;
    if (k < 60) continue;
    ++scored;
    lost += est.status() == TrackStatus::kLost ? 1 : 0;
  }
  EXPECT_GT(reinits, 10);
  EXPECT_GT(lost, scored / 2) << lost << " of " << scored << " frames lost, " << reinits
                              << " re-initialisations";
  // A periodic stream after the same start is never lost.
  Generator gen{model, model->training[1].style, kTwoPi / 1.0, 0.3, 0.4};
  Estimator steady = make();
  for (int k = 0; k < 360; ++k) {
    steady.update(k * dt, gen.frame(k * dt));
    if (k >= 12) {
      EXPECT_NE(steady.status(), TrackStatus::kLost) << "frame " << k;
    }
  }
}

TEST_F(EstimatorTest, OneWildValueMovesTheNextForecastsLittle) {
  // One frame with one channel at 1e6 deg (a corrupt value that is still finite, so
  // the frame is valid), or 175 deg out (an Euler flip, as 08_09's rthumb.rz has one
  // frame of): the channel's offset does not take it (a lone value beyond the gate waits
  // for the next frame to tell a spike from a shift; the flip moved it 4.8 deg, the 1e6
  // the clamp's 90 / N, 2e4 deg before the clamp), so the next forecasts of that channel
  // stay within a degree of those of the clean stream, and half a second later too.
  const int wild = 4, at = 150;
  struct Run {
    Forecast f;
    double offset;
  };
  auto run = [&](double corrupt, int after) {
    Generator gen{model, model->training[0].style, kTwoPi / 1.0, 0.2, 0.3};
    Estimator est = make();
    Run r;
    for (int k = 0; k <= at + after; ++k) {
      Eigen::VectorXd y = gen.frame(k * dt);
      if (k == at) y(wild) += corrupt;
      est.update(k * dt, y);
    }
    est.forecast(30, dt, r.f);
    r.offset = est.offset()(wild);
    return r;
  };
  for (double corrupt : {1e6, 175.0}) {
    for (int after : {1, 30}) {
      const Run clean = run(0.0, after), hit = run(corrupt, after);
      const float worst = (hit.f.mean.row(wild) - clean.f.mean.row(wild)).cwiseAbs().maxCoeff();
      EXPECT_LT(worst, 1.0f) << "deg, " << after << " frame(s) after a value " << corrupt << " deg out";
      EXPECT_NEAR(hit.offset, clean.offset, 0.2) << "deg, " << after << " frame(s) after";
      EXPECT_TRUE(hit.f.mean.allFinite() && hit.f.std.allFinite());
    }
  }
}

TEST_F(EstimatorTest, AShiftBeyondTheGateIsStillTakenByTheOffset) {
  // The other side of the spike rule: a channel that moves 40 deg and stays there (a
  // re-fitted marker; beyond the gate, short of the snap) is taken into its offset from
  // its second frame on, and forecast within a few degrees of its new level 0.5 s later.
  const int moved = 5, at = 150;
  Generator gen{model, model->training[0].style, kTwoPi / 1.0, 0.2, 0.3};
  Estimator est = make();
  for (int k = 0; k < at; ++k) est.update(k * dt, gen.frame(k * dt));
  const double before = est.offset()(moved);
  Eigen::VectorXd y = gen.frame(at * dt);
  y(moved) += 40.0;
  est.update(at * dt, y);
  EXPECT_NEAR(est.offset()(moved), before, 0.2) << "one frame: not yet";
  for (int k = at + 1; k <= at + 30; ++k) {
    y = gen.frame(k * dt);
    y(moved) += 40.0;
    est.update(k * dt, y);
  }
  EXPECT_GT(est.offset()(moved) - before, 30.0) << "deg, 0.5 s into the shift";
  Forecast f;
  est.forecast(6, dt, f);
  const double truth = gen.frame((at + 36) * dt)(moved) + 40.0;
  EXPECT_NEAR(f.mean(moved, 5), truth, 5.0) << "deg, 0.1 s ahead on the new level";
}

TEST_F(EstimatorTest, TheClocksOriginDoesNotMatter) {
  // docs/protocol.md: t may start at any value. The same frames stamped from 0, from -5000 s
  // and from a Unix time give the same forecasts.
  auto run = [&](double t0) {
    Generator gen{model, model->training[1].style, kTwoPi / 1.05, 0.9, 0.4};
    Estimator est = make();
    Forecast f;
    for (int k = 0; k < 150; ++k) est.update(t0 + k * dt, gen.frame(k * dt));
    est.forecast(30, dt, f);
    return f;
  };
  const Forecast zero = run(0.0);
  ASSERT_TRUE(zero.mean.allFinite());
  for (double t0 : {-5000.0, -0.37, 1.7656e9}) {
    const Forecast f = run(t0);
    ASSERT_TRUE(f.mean.allFinite() && f.std.allFinite()) << "t0 = " << t0;
    EXPECT_LT((f.mean - zero.mean).cwiseAbs().maxCoeff(), 0.01f) << "deg, t0 = " << t0;
    EXPECT_LT((f.std - zero.std).cwiseAbs().maxCoeff(), 0.01f) << "deg, t0 = " << t0;
  }
}

TEST_F(EstimatorTest, AnAllMissingFrameOnlyPropagates) {
  Generator gen{model, model->training[0].style, kTwoPi / 1.0, 0.5, 0.3};
  Estimator est = make();
  for (int k = 0; k < 60; ++k) est.update(k * dt, gen.frame(k * dt));
  const double phi = est.phase(), omega = est.omega();
  const UpdateResult r =
      est.update(60 * dt, Eigen::VectorXd::Constant(model->channel_count(), NAN));
  EXPECT_EQ(r.observed, 0);
  EXPECT_FALSE(r.accepted);
  EXPECT_NEAR(est.phase(), wrap_phase(phi + omega * dt), 1e-12);
}

TEST_F(EstimatorTest, BadCallsThrowAndLeaveTheStateAlone) {
  Generator gen{model, model->training[0].style, kTwoPi / 1.0, 0.5, 0.3};
  Estimator est = make();
  for (int k = 0; k < 30; ++k) est.update(k * dt, gen.frame(k * dt));
  const double phi = est.phase();
  EXPECT_THROW(est.update(29 * dt, gen.frame(29 * dt)), Error);  // time does not increase
  EXPECT_THROW(est.update(31 * dt, Eigen::VectorXd::Zero(3)), Error);
  EXPECT_THROW(est.update(NAN, gen.frame(0)), Error);
  EXPECT_EQ(est.phase(), phi);
  // A configuration that would divide by zero, size a buffer below nothing or never
  // decay is refused, and the message names the setting.
  const std::pair<void (*)(EstimatorConfig&), const char*> broken[] = {
      {[](EstimatorConfig& c) { c.forgetting = 0.0; }, "forgetting"},
      {[](EstimatorConfig& c) { c.cycle_memory.memory_s = 0.0; }, "cycle_memory.memory_s"},
      {[](EstimatorConfig& c) { c.cycle_memory.prior_cycles = 0.0; }, "cycle_memory.prior_cycles"},
      {[](EstimatorConfig& c) { c.cycle_memory.bins = 2; }, "cycle_memory.bins"},
      {[](EstimatorConfig& c) { c.speed_check_s = -1.0; }, "speed_check_s"},
      {[](EstimatorConfig& c) { c.history_frames = 0; }, "history_frames"},
      {[](EstimatorConfig& c) { c.q_scale = 0.0; }, "q_scale"},
      {[](EstimatorConfig& c) { c.forecast_q_scale = -1.0; }, "forecast_q_scale"},
      {[](EstimatorConfig& c) { c.carry.horizon_s = 0.0; }, "carry.horizon_s"},
      {[](EstimatorConfig& c) { c.em.offset_prior_frames = 0.0; }, "em.offset_prior_frames"},
      {[](EstimatorConfig& c) { c.em.snap_frames = 0; }, "em.snap_frames"},
      {[](EstimatorConfig& c) { c.robust_scale = 0.0; }, "robust_scale"},
      {[](EstimatorConfig& c) { c.r_floor_scale = 0.0; }, "r_floor_scale"},
      {[](EstimatorConfig& c) { c.r_min_deg = 0.0; }, "r_min_deg"},
      {[](EstimatorConfig& c) { c.gate_level = -1.0; }, "gate_level"},
      {[](EstimatorConfig& c) { c.max_gap_s = 0.0; }, "max_gap_s"},
      {[](EstimatorConfig& c) { c.change.quantile = 1.0; }, "change.quantile"},
      {[](EstimatorConfig& c) { c.change.frames = 0; }, "change.frames"},
      {[](EstimatorConfig& c) { c.warmup_s = -0.1; }, "warmup_s"},
      {[](EstimatorConfig& c) { c.stability.reinits = 0; }, "stability.reinits"},
      {[](EstimatorConfig& c) { c.hold.memory_s = 0.0; }, "hold.memory_s"},
      {[](EstimatorConfig& c) { c.unseen_shrink = 1.5; }, "unseen_shrink"},
      {[](EstimatorConfig& c) { c.forecast_r_s = -1.0; }, "forecast_r_s"},
  };
  for (const auto& [breaks, setting] : broken) {
    EstimatorConfig c;
    breaks(c);
    try {
      make(c);
      ADD_FAILURE() << setting << " out of range was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(setting), std::string::npos) << e.what();
    }
  }
  // What a switched-off feature does not use is not checked.
  EstimatorConfig off;
  off.em.offsets = false;
  off.em.offset_prior_frames = 0.0;
  off.robust = false;
  off.robust_scale = 0.0;
  EXPECT_NO_THROW(make(off));
  EXPECT_EQ(est.frames(), 30u);
}

TEST_F(EstimatorTest, AChangeWindowLongerThanTheFrameIsSafe) {
  // change_frames beyond the channel count (12 here): its median once sorted the frame's
  // work space, past its end (an Eigen assertion in Debug, a heap overflow under ASan).
  Generator gen{model, model->training[0].style, kTwoPi / 1.0, 0.5, 0.3};
  EstimatorConfig c;
  c.change.frames = 3 * model->channel_count();
  Estimator est = make(c);
  for (int k = 0; k < 180; ++k) est.update(k * dt, gen.frame(k * dt));
  EXPECT_EQ(est.status(), TrackStatus::kTracking);
  EXPECT_LT(phase_error(est.phase(), gen.phase(179 * dt)), 0.1);
}

TEST_F(EstimatorTest, AGapReinitialisesAndResetForgetsEverything) {
  Generator gen{model, model->training[0].style, kTwoPi / 1.0, 0.5, 0.3};
  EstimatorConfig c;
  c.max_gap_s = 0.5;
  Estimator est = make(c);
  for (int k = 0; k < 30; ++k) est.update(k * dt, gen.frame(k * dt));
  EXPECT_TRUE(est.update(29 * dt + 0.8, gen.frame(29 * dt + 0.8)).initialised);
  est.reset();
  EXPECT_FALSE(est.initialised());
  EXPECT_TRUE(est.update(-5.0, gen.frame(0.0)).initialised) << "after reset any time is accepted";
}

TEST_F(EstimatorTest, IsDeterministicAndResetEqualsFresh) {
  Generator gen{model, model->training[5].style, kTwoPi / 0.88, 1.5, 0.5};
  std::vector<Eigen::VectorXd> frames;
  for (int k = 0; k < 90; ++k) frames.push_back(gen.frame(k * dt));
  auto run = [&](Estimator& e) {
    Forecast f;
    for (int k = 0; k < 90; ++k) e.update(k * dt, frames[static_cast<size_t>(k)]);
    e.forecast(30, dt, f);
    return Eigen::MatrixXf(f.mean);
  };
  Estimator a = make(), b = make();
  const Eigen::MatrixXf first = run(a);
  EXPECT_EQ(first, run(b));
  a.reset();
  EXPECT_EQ(first, run(a));
}

TEST_F(EstimatorTest, ForecastStdIsPositiveAndGrowsWithTheHorizon) {
  Generator gen{model, model->training[0].style, kTwoPi / 1.0, 0.5, 0.5};
  Estimator est = make();
  for (int k = 0; k < 60; ++k) est.update(k * dt, gen.frame(k * dt));
  Forecast f;
  est.forecast(30, dt, f);
  ASSERT_EQ(f.mean.cols(), 30);
  EXPECT_GT(f.std.minCoeff(), 0.0);
  EXPECT_GE(f.std.col(29).mean(), f.std.col(0).mean());
  EXPECT_THROW(Estimator(model, table).forecast(30, dt, f), Error) << "no frame yet";
}

TEST(Preset, NamesParse) {
  EXPECT_EQ(parse_preset("paper"), Preset::kPaper);
  EXPECT_EQ(parse_preset("default"), Preset::kProduct);
  EXPECT_THROW(parse_preset("fast"), Error);
  const EstimatorConfig paper = EstimatorConfig::preset(Preset::kPaper);
  EXPECT_FALSE(paper.em.offsets);
  EXPECT_FALSE(paper.change.enabled);
  EXPECT_FALSE(paper.em.style_prior_at_mean);
}

}  // namespace
}  // namespace phasecast
