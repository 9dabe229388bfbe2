// The root model: its cycles over the cadence recovered from trials made of them, read
// between grid phases, and refused by name when inconsistent.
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

/// The true root channel ch at phase phi and cadence omega: a speed that grows with the
/// cadence and more than in proportion (the stride lengthens), surging twice a cycle, and a
/// sway once a cycle.
double truth(int ch, double phi, double omega) {
  const double mean = 0.1 * (ch + 1) + 0.12 * omega + 0.01 * omega * omega;
  return mean * (1.0 + 0.1 * std::cos(2.0 * phi + ch)) + 0.02 * std::sin(phi + ch);
}

RootTrial trial_of(double omega, double phi0, int frames, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  RootTrial t;
  t.omega_rad_s = omega;
  t.channels.resize(frames, kRootMotionChannels);
  for (int f = 0; f < frames; ++f) {
    const double phi = phi0 + kTwoPi * f / 55.0;  // 55 frames a cycle
    t.phase_rad.push_back(phi);
    for (int ch = 0; ch < kRootMotionChannels; ++ch) t.channels(f, ch) = truth(ch, phi, omega) + n(rng);
  }
  return t;
}

TEST(RootModel, FitRecoversTheCyclesOverTheCadenceAndTheNoise) {
  const std::vector<double> omegas = {4.5, 5.5, 6.5, 8.0, 9.0, 10.5};
  std::vector<RootTrial> trials;
  for (size_t i = 0; i < omegas.size(); ++i)
    trials.push_back(trial_of(omegas[i], 0.7 * static_cast<double>(i), 160, 0.01, static_cast<unsigned>(i + 3)));
  const RootModel m = fit_root_model(RootFrame{}, trials, 32);
  ASSERT_NO_THROW(m.validate(1));
  ASSERT_EQ(m.phases(), 32);
  for (int ch = 0; ch < kRootMotionChannels; ++ch) EXPECT_NEAR(std::sqrt(m.noise_var(ch)), 0.01, 0.002) << ch;
  // At the trials' cadences and between them, on the grid and between grid phases (read
  // linearly: off the true curve by at most its curvature over half a grid step).
  Eigen::VectorXd out(kRootMotionChannels);
  for (double omega : {4.5, 6.0, 7.2, 10.5})
    for (double phi : {0.0, 0.05, 1.3, 4.44, -2.0, 13.0}) {
      m.mean(phi, omega, out);
      for (int ch = 0; ch < kRootMotionChannels; ++ch)
        EXPECT_NEAR(out(ch), truth(ch, phi, omega), 0.02) << "omega " << omega << " phi " << phi << " channel " << ch;
    }
}

TEST(RootModel, TooFewTrialsCadencesOrFramesAndInconsistentModelsAreNamed) {
  const RootTrial slow = trial_of(5.0, 0.0, 160, 0.0, 1), mid = trial_of(6.5, 1.0, 160, 0.0, 2),
                  fast = trial_of(8.0, 2.0, 160, 0.0, 3);
  EXPECT_THROW(fit_root_model(RootFrame{}, {slow, mid}, 32), Error);  // 2 trials for 3 bases
  try {
    fit_root_model(RootFrame{}, {slow, mid, trial_of(6.5, 0.3, 160, 0.0, 4)}, 32);
    FAIL() << "two cadences fitted a square";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("fewer than 3 distinct values"), std::string::npos) << e.what();
  }
  try {
    fit_root_model(RootFrame{}, {slow, mid, trial_of(8.0, 0.0, 12, 0.0, 1)}, 32);
    FAIL() << "a 12-frame trial was fitted with 9 harmonic terms";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("trial 2 has 12 frames, too few for 4 harmonics"), std::string::npos) << e.what();
  }
  const RootModel m = fit_root_model(RootFrame{}, {slow, mid, fast}, 16);
  auto error = [&](const RootModel& r) {
    try {
      r.validate(3);
      return std::string();
    } catch (const Error& e) {
      return std::string(e.what());
    }
  };
  EXPECT_EQ(error(m), "");
  RootModel bad = m;
  bad.bases.pop_back();
  EXPECT_NE(error(bad).find("2 bases, expected 3"), std::string::npos) << error(bad);
  bad = m;
  bad.bases[1](3, 2) = std::nan("");
  EXPECT_NE(error(bad).find("basis 1 has a value that is not finite"), std::string::npos);
  bad = m;
  bad.frame.lateral_local = bad.frame.forward_local;
  EXPECT_NE(error(bad).find("unit and orthogonal"), std::string::npos);
  bad = m;
  bad.frame.joint = 3;
  EXPECT_NE(error(bad).find("body root joint 3 is not one of the 3 joints"), std::string::npos);
  Eigen::VectorXd out(kRootMotionChannels), short_out(3);
  EXPECT_THROW(m.mean(std::nan(""), 6.0, out), Error);
  EXPECT_THROW(m.mean(0.0, std::nan(""), out), Error);
  EXPECT_THROW(m.mean(0.0, 6.0, short_out), Error);
}

}  // namespace
}  // namespace phasecast
