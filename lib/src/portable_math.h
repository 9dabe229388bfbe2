/// @file
/// Elementary functions whose results do not depend on the CPU, for the training path.
///
/// glibc picks an FMA build of exp, log, sin, cos and pow at load time on CPUs that have
/// FMA and AVX2, and its last bits differ from the baseline build's: a model trained on
/// one x86-64 CPU then differs from the same command's model on another, and the shipped
/// model could not be reproduced by its own command everywhere. SLEEF's pure-C scalar
/// functions (Debian: libsleef-dev) are one build with no FMA and no dispatch, within
/// 1 ULP of the exact value, so training gives the same bytes on every x86-64 CPU. The
/// estimator's per-frame kernels do not use them (they may be dispatched, kernel.h);
/// forward kinematics and the Euler decomposition do, because training runs them too
/// (root motion, reference angles).
#pragma once

#include <sleef.h>

#include <Eigen/Core>

namespace phasecast::portable {

inline double exp(double x) { return Sleef_expd1_u10purec(x); }
inline double log(double x) { return Sleef_logd1_u10purec(x); }
inline double sin(double x) { return Sleef_sind1_u10purec(x); }
inline double cos(double x) { return Sleef_cosd1_u10purec(x); }
inline double asin(double x) { return Sleef_asind1_u10purec(x); }
inline double atan2(double y, double x) { return Sleef_atan2d1_u10purec(y, x); }

/// Element-wise exp and log of an Eigen array expression with the functions above (Eigen's
/// own .exp() / .log() fall back to the C library's for the elements its packets leave).
template <typename Derived>
auto exp(const Eigen::ArrayBase<Derived>& a) {
  return a.unaryExpr([](double v) { return portable::exp(v); });
}
template <typename Derived>
auto log(const Eigen::ArrayBase<Derived>& a) {
  return a.unaryExpr([](double v) { return portable::log(v); });
}

}  // namespace phasecast::portable
