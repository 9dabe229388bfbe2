#include <gtest/gtest.h>

#include <memory>

#include "phasecast/basis.h"
#include "phasecast/error.h"
#include "phasecast/estimator.h"
#include "phasecast/evaluation.h"
#include "phasecast/style_match.h"
#include "phasecast/training.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::kTwoPi;

/// A model of two smooth bases over 3 channels with three trials of the given postures.
Model model_with_postures(const std::vector<Eigen::Vector3d>& postures) {
  Model m;
  const int C = 16, D = 3;
  m.channels = {"a.rx", "a.ry", "a.rz"};
  m.phases = C;
  for (int j = 0; j < 2; ++j) {
    Eigen::MatrixXd y(C, D);
    for (int c = 0; c < C; ++c)
      for (int d = 0; d < D; ++d) y(c, d) = test::basis_value(j, d, kTwoPi * c / C);
    m.bases.emplace_back(GpHyper{100.0, 2.0, 1.0, 1e3}, y);
  }
  for (size_t i = 0; i < postures.size(); ++i)
    m.training.push_back({std::string("t").append(std::to_string(i)), 1.0, 0.0, 0.1, Eigen::Vector2d(1.0, 0.1 * i), postures[i]});
  m.mean_style = Eigen::Vector2d(1.0, 0.1);
  m.singular_values = Eigen::Vector2d(10.0, 2.0);
  m.r_deg2 = Eigen::VectorXd::Ones(D);
  m.omega_min = 4.0;
  m.omega_max = 9.0;
  return m;
}

std::string why_not(const Model& m) { return StyleMatcher::unavailable_because(m); }

/// The same without observation noise: sigma is the trials' spread alone.
Model noiseless(Model m) {
  m.r_deg2.setZero();
  return m;
}

TEST(StyleMatch, TheDistanceIsTheRmsZScoreOverTheChannelsThatDiffer) {
  // Channel z is 7 in every trial: without noise it tells no trial from another, and
  // carries no weight.
  const Model m = noiseless(model_with_postures({{0.0, 10.0, 7.0}, {2.0, 10.0, 7.0}, {4.0, 16.0, 7.0}}));
  const StyleMatcher matcher(m);
  ASSERT_EQ(matcher.trial_count(), 3);
  // sigma_x = std(0, 2, 4) = sqrt(8/3); sigma_y = std(10, 10, 16) = sqrt(8).
  const double sx = std::sqrt(8.0 / 3.0), sy = std::sqrt(8.0);
  const StyleMatch at = matcher.match_posture(Eigen::Vector3d(1.5, 11.0, -50.0));
  ASSERT_EQ(at.distance.size(), 3u);
  auto expected = [&](double x, double y) { return std::sqrt((std::pow((1.5 - x) / sx, 2) + std::pow((11.0 - y) / sy, 2)) / 2.0); };
  EXPECT_NEAR(at.distance[0], expected(0.0, 10.0), 1e-12);
  EXPECT_NEAR(at.distance[1], expected(2.0, 10.0), 1e-12);
  EXPECT_NEAR(at.distance[2], expected(4.0, 16.0), 1e-12);
  EXPECT_EQ(at.nearest, 1);
  EXPECT_EQ(nearest_first(at), (std::vector<size_t>{1, 0, 2}));
  const StyleMatch own = matcher.match_posture(m.training[2].posture_deg);
  EXPECT_EQ(own.nearest, 2);
  EXPECT_EQ(own.distance[2], 0.0);
}

TEST(StyleMatch, ChannelsAreScaledByTheNoiseOfACyclesPostureToo) {
  // R = 3 deg^2 and one-second cycles at 60 Hz: a posture is known to R / 60 per channel.
  Model m = model_with_postures({{0.0, 10.0, 7.0}, {2.0, 10.0, 7.0}});
  m.r_deg2.setConstant(3.0);
  const StyleMatcher matcher(m);
  const double sx2 = 1.0 + 3.0 / 60.0, s2 = 3.0 / 60.0;  // var(0, 2) = 1
  const StyleMatch at = matcher.match_posture(Eigen::Vector3d(0.5, 10.2, 6.9));
  EXPECT_NEAR(at.distance[0], std::sqrt((0.25 / sx2 + 0.04 / s2 + 0.01 / s2) / 3.0), 1e-12);
  EXPECT_EQ(at.nearest, 0);
}

TEST(StyleMatch, ThePostureIsTheBasesAveragedOverThePhasePlusTheOffsets) {
  const Model m = model_with_postures({{0.0, 1.0, 2.0}, {1.0, 0.0, 2.0}});
  const StyleMatcher matcher(m);
  const Eigen::Vector2d w(0.8, -0.6);
  const Eigen::Vector3d offset(1.5, -2.0, 0.25);
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(3);
  for (int c = 0; c < m.phases; ++c) expected += m.mean(kTwoPi * c / m.phases, w) / m.phases;
  expected += offset;
  Eigen::VectorXd posture;
  matcher.posture(w, offset, posture);
  EXPECT_LT((posture - expected).cwiseAbs().maxCoeff(), 1e-12) << posture.transpose() << " vs " << expected.transpose();
  const StyleMatch a = matcher.match(w, offset), b = matcher.match_posture(expected);
  EXPECT_NEAR(a.distance[0], b.distance[0], 1e-9);
  EXPECT_NEAR(a.distance[1], b.distance[1], 1e-9);
}

TEST(StyleMatch, AModelThatCannotBeMatchedSaysWhy) {
  EXPECT_EQ(why_not(model_with_postures({{0.0, 1.0, 2.0}, {1.0, 0.0, 2.0}})), "");
  EXPECT_NE(why_not(model_with_postures({{0.0, 1.0, 2.0}})).find("1 training trial(s)"), std::string::npos);
  EXPECT_NE(why_not(noiseless(model_with_postures({{1.0, 1.0, 2.0}, {1.0, 1.0, 2.0}}))).find("all have the same posture"),
            std::string::npos);
  Model older = model_with_postures({{0.0, 1.0, 2.0}, {1.0, 0.0, 2.0}});
  for (auto& t : older.training) t.posture_deg.resize(0);
  EXPECT_NE(why_not(older).find("training trial t0 has no posture"), std::string::npos) << why_not(older);
  try {
    StyleMatcher matcher(older);
    FAIL() << "a model without postures was matched against";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("retrain it"), std::string::npos) << e.what();
  }
}

TEST(StyleMatch, WrongSizesAndNonFinitePosturesAreNamed) {
  const StyleMatcher matcher(model_with_postures({{0.0, 1.0, 2.0}, {1.0, 0.0, 2.0}}));
  Eigen::VectorXd out;
  try {
    matcher.posture(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), out);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("style has 3 entries and offsets 3, expected J = 2 and D = 3"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(matcher.match_posture(Eigen::Vector2d::Zero()), Error);
  EXPECT_THROW(matcher.match_posture(Eigen::Vector3d(0.0, std::nan(""), 0.0)), Error);
}

// End to end: trials that differ in posture (basis 0 carries it), a model trained on them,
// and a fresh take of each streamed for 2 s with noise and another start phase.
struct Trial {
  Eigen::Vector2d style;
  double period_s;
};
const std::vector<Trial> kTrials = {{{0.7, 0.3}, 1.0}, {{0.9, -0.2}, 0.9}, {{1.1, 0.4}, 1.1}, {{1.3, 0.0}, 0.8}};

std::shared_ptr<const Model> trained_on_postures() {
  std::vector<MotionClip> clips;
  for (size_t i = 0; i < kTrials.size(); ++i)
    clips.push_back(test::make_clip(std::string("t").append(std::to_string(i)), kTrials[i].style, kTrials[i].period_s, 0.4 * i, 3.0, 12, 60.0,
                                    0.3, static_cast<unsigned>(i + 1)));
  TrainOptions o;
  o.styles = 2;
  o.phases = 32;
  o.rate_hz = 60.0;
  o.map_iterations = 50;
  return std::make_shared<const Model>(train_model(clips, o));
}

TEST(StyleMatch, AStreamIsMatchedToTheTrialItMovesLikeAfterTwoSeconds) {
  const auto model = trained_on_postures();
  ASSERT_EQ(model->training.size(), kTrials.size());
  // The recorded posture is the trial's cycle averaged over the phase: basis 0's
  // constant term scaled by the trial's first style weight (the harmonics average out).
  for (size_t i = 0; i < kTrials.size(); ++i)
    for (int d = 0; d < 12; ++d)
      EXPECT_NEAR(model->training[i].posture_deg(d), kTrials[i].style(0) * 5.0 * ((d % 7) - 3), 0.3)
          << model->training[i].trial << " channel " << d;
  const auto table = std::make_shared<const BasisTable>(*model);
  const StyleMatcher matcher(*model);
  for (size_t i = 0; i < kTrials.size(); ++i) {
    const MotionClip take = test::make_clip("take", kTrials[i].style, kTrials[i].period_s * 1.03, 2.5, 2.0, 12, 60.0, 0.5, 99);
    Estimator est(model, table, EstimatorConfig::preset(Preset::kProduct));
    for (Eigen::Index t = 0; t < take.frames(); ++t) est.update(t / 60.0, take.joints.row(t).transpose());
    const StyleMatch m = matcher.match(est.style(), est.offset());
    EXPECT_EQ(model->training[static_cast<size_t>(m.nearest)].trial, std::string("t").append(std::to_string(i)));
  }
}

TEST(StyleMatch, EvalMatchesEachSegmentAtTheTimeAskedOrAtItsEnd) {
  const auto model = trained_on_postures();
  auto segment = [](size_t i, double seconds) {
    const MotionClip take = test::make_clip("take", kTrials[i].style, kTrials[i].period_s, 1.0, seconds, 12, 60.0, 0.3, 7);
    return Segment{std::string("s").append(std::to_string(i)), take.joints, {}};
  };
  EvalOptions opt;
  opt.keep_series = false;
  opt.style_at_s = 2.0;
  const EvalResult r = evaluate_online(model, {segment(3, 3.0), segment(0, 1.5)}, EstimatorConfig{}, opt);
  ASSERT_TRUE(r.segments[0].style && r.segments[1].style);
  EXPECT_NEAR(r.segments[0].style_at_s_used, 2.0, 1e-9);
  EXPECT_NEAR(r.segments[1].style_at_s_used, 1.5 + 1.0 / 60.0, 1e-9) << "the last frame of a shorter segment";
  EXPECT_EQ(r.segments[0].style->nearest, 3);
  EXPECT_EQ(r.segments[0].style->distance.size(), kTrials.size());
  opt.style_at_s = 0.0;
  EXPECT_FALSE(evaluate_online(model, {segment(3, 3.0)}, EstimatorConfig{}, opt).segments[0].style);
}

}  // namespace
}  // namespace phasecast
