/// @file
/// Synthetic periodic motion for tests: known bases, styles, periods and phases.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "phasecast/constants.h"
#include "phasecast/mocap.h"

namespace phasecast::test {

/// The text with every LF turned into CRLF, as some capture systems write their files.
inline std::string with_crlf(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '\n') out += '\r';
    out += c;
  }
  return out;
}

using phasecast::kTwoPi;

/// J smooth periodic bases over D channels: basis j, channel d at phase phi (degrees).
/// Basis 0 carries per-channel offsets (a posture); the others add harmonics.
inline double basis_value(int j, int d, double phi) {
  const double a = 10.0 + 3.0 * ((d * 7 + j * 3) % 5);
  const double p = 0.37 * d + 1.1 * j;
  switch (j) {
    case 0: return 5.0 * ((d % 7) - 3) + a * std::sin(phi + p);
    case 1: return a * std::sin(2.0 * phi + p) + 0.5 * a * std::cos(phi + 0.2 * d);
    case 2: return 0.6 * a * std::cos(3.0 * phi + p);
    default: return 0.4 * a * std::sin((j + 1) * phi + p);
  }
}

/// A clip sampled at `rate_hz`: frame t has phase phi0 + 2 pi t / (period_s rate_hz),
/// angles sum_j style_j basis_j(phi) + Gaussian noise of `noise_deg`.
inline MotionClip make_clip(const std::string& name, const Eigen::VectorXd& style, double period_s, double phi0,
                            double duration_s, int D, double rate_hz = 120.0, double noise_deg = 0.0,
                            unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const int T = static_cast<int>(std::round(duration_s * rate_hz)) + 1;
  MotionClip clip;
  clip.name = name;
  clip.rate_hz = rate_hz;
  for (int d = 0; d < D; ++d) clip.joint_channels.push_back("bone" + std::to_string(d / 3) + ".r" + "xyz"[d % 3]);
  clip.root_channels = {"root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz"};
  clip.root = Eigen::MatrixXd::Zero(T, 6);
  clip.joints.resize(T, D);
  for (int t = 0; t < T; ++t) {
    const double phi = phi0 + kTwoPi * t / (period_s * rate_hz);
    for (int d = 0; d < D; ++d) {
      double v = 0.0;
      for (int j = 0; j < style.size(); ++j) v += style(j) * basis_value(j, d, phi);
      clip.joints(t, d) = v + noise_deg * noise(rng);
    }
  }
  return clip;
}

/// |a - b| as an angle, wrapped to [0, pi] (radians).
inline double phase_error(double a, double b) { return std::abs(std::remainder(a - b, kTwoPi)); }

/// Frobenius-norm relative difference.
inline double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

}  // namespace phasecast::test
