// The root model: bases recovered from trials made of them, read between grid phases,
// and refused by name when inconsistent.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "phasecast/error.h"
#include "phasecast/root_model.h"
#include "phasecast/training.h"
#include "synthetic.h"

namespace phasecast {
namespace {

using test::kTwoPi;

/// Basis j's channel ch at phase phi: a constant and the first two harmonics, as a walk's
/// speed (a mean and a surge twice a cycle) and sway (once a cycle) have them.
double true_basis(int j, int ch, double phi) {
  return (1.0 + j) * (ch + 1) * 0.1 + 0.05 * (ch + 1) * std::cos(2.0 * phi + j) + 0.02 * std::sin(phi + ch);
}

RootTrial trial_of(const Eigen::Vector2d& style, double phi0, int frames, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  RootTrial t;
  t.style = style;
  t.channels.resize(frames, kRootMotionChannels);
  for (int f = 0; f < frames; ++f) {
    const double phi = phi0 + kTwoPi * f / 55.0;  // 55 frames a cycle
    t.phase_rad.push_back(phi);
    for (int ch = 0; ch < kRootMotionChannels; ++ch)
      t.channels(f, ch) = style(0) * true_basis(0, ch, phi) + style(1) * true_basis(1, ch, phi) + n(rng);
  }
  return t;
}

TEST(RootModel, FitRecoversTheBasesAndTheNoiseFromTrialsMadeOfThem) {
  const std::vector<Eigen::Vector2d> styles = {{1.0, 0.2}, {0.6, 0.6}, {1.3, -0.3}, {0.9, 0.9}, {1.2, 0.5}};  // rho_0 = 0
  std::vector<RootTrial> trials;
  for (size_t i = 0; i < styles.size(); ++i) trials.push_back(trial_of(styles[i], 0.7 * i, 160, 0.01, static_cast<unsigned>(i + 3)));
  const RootModel m = fit_root_model(RootFrame{}, trials, 32);
  ASSERT_NO_THROW(m.validate(2, 1));
  ASSERT_EQ(m.phases(), 32);
  double worst = 0;
  for (int c = 0; c < 32; ++c)
    for (int ch = 0; ch < kRootMotionChannels; ++ch)
      for (int j = 0; j < 2; ++j) worst = std::max(worst, std::abs(m.bases[j + 1](c, ch) - true_basis(j, ch, kTwoPi * c / 32)));
  for (int c = 0; c < 32; ++c) worst = std::max(worst, m.bases[0].row(c).cwiseAbs().maxCoeff());
  // 0.01 of noise on 160 frames gives each trial's 9 harmonic terms ~0.0025 of error; the
  // styles' spread (~0.3) multiplies it by a few in the bases.
  EXPECT_LT(worst, 0.025);
  for (int ch = 0; ch < kRootMotionChannels; ++ch) EXPECT_NEAR(std::sqrt(m.noise_var(ch)), 0.01, 0.002) << ch;
  // Between grid phases the mean is read linearly: off the true curve by at most the
  // curvature over half a grid step.
  Eigen::VectorXd out(kRootMotionChannels);
  const Eigen::Vector2d w(0.7, 0.4);
  for (double phi : {0.05, 1.3, 4.44, -2.0, 13.0}) {
    m.mean(phi, w, out);
    for (int ch = 0; ch < kRootMotionChannels; ++ch)
      EXPECT_NEAR(out(ch), w(0) * true_basis(0, ch, phi) + w(1) * true_basis(1, ch, phi), 0.01) << phi << " " << ch;
  }
}

TEST(RootModel, TooFewTrialsOrFramesAndInconsistentModelsAreNamed) {
  const RootTrial one = trial_of({1.0, 0.2}, 0.0, 160, 0.0, 1);
  EXPECT_THROW(fit_root_model(RootFrame{}, {one, one}, 32), Error);  // 2 trials for 3 bases
  RootTrial short_trial = trial_of({1.0, 0.2}, 0.0, 12, 0.0, 1);
  try {
    fit_root_model(RootFrame{}, {one, one, short_trial}, 32);
    FAIL() << "a 12-frame trial was fitted with 9 harmonic terms";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("trial 2 has 12 frames, too few for 4 harmonics"), std::string::npos) << e.what();
  }
  RootModel m = fit_root_model(RootFrame{}, {one, trial_of({0.5, 0.9}, 1.0, 160, 0.0, 2), trial_of({0.2, 0.1}, 2.0, 160, 0.0, 3)}, 16);
  auto error = [&](const RootModel& r, int J) {
    try {
      r.validate(J, 3);
      return std::string();
    } catch (const Error& e) {
      return std::string(e.what());
    }
  };
  EXPECT_EQ(error(m, 2), "");
  EXPECT_NE(error(m, 3).find("3 bases, expected J + 1 = 4"), std::string::npos);
  RootModel bad = m;
  bad.bases[1](3, 2) = std::nan("");
  EXPECT_NE(error(bad, 2).find("basis 1 has a value that is not finite"), std::string::npos);
  bad = m;
  bad.frame.lateral_local = bad.frame.forward_local;
  EXPECT_NE(error(bad, 2).find("unit and orthogonal"), std::string::npos);
  bad = m;
  bad.frame.joint = 3;
  EXPECT_NE(error(bad, 2).find("body root joint 3 is not one of the 3 joints"), std::string::npos);
  Eigen::VectorXd out(kRootMotionChannels);
  EXPECT_THROW(m.mean(std::nan(""), Eigen::Vector2d(1, 0), out), Error);
  EXPECT_THROW(m.mean(0.0, Eigen::Vector3d(1, 0, 0), out), Error);
}

}  // namespace
}  // namespace phasecast
