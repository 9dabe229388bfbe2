#include "phasecast/estimator/change_detector.h"

#include <algorithm>
#include <cmath>

namespace phasecast {

namespace {
/// The p-quantile of |z|, z ~ N(0, 1): sqrt(2) erfinv(p), by bisection.
double abs_normal_quantile(double p) {
  double lo = 0.0, hi = 10.0;
  for (int i = 0; i < 80; ++i) {
    const double mid = 0.5 * (lo + hi);
    (std::erf(mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
}  // namespace

ChangeDetector::ChangeDetector(const ChangeConfig& config, double gate_level)
    : levels_(config.frames), sorted_(config.frames) {
  // The thresholds are stated for the median |z|; at another quantile they scale like
  // that quantile of |N(0, 1)| does.
  const double scale = abs_normal_quantile(config.quantile) / abs_normal_quantile(0.5);
  floor_ = kChangeFloor * scale;
  cap_ = gate_level * scale;
  start_ = scale;
  reset();
}

void ChangeDetector::reset() {
  levels_.clear();
  long_level_ = start_;
}

bool ChangeDetector::fired() {
  levels_.push(level_);
  if (!levels_.full()) return false;
  const int F = levels_.capacity();
  std::copy(levels_.held().begin(), levels_.held().end(), sorted_.data());
  std::nth_element(sorted_.data(), sorted_.data() + F / 2, sorted_.data() + F);
  const double short_level = sorted_(F / 2);
  return short_level > floor_ && short_level > kChangeRatio * long_level_;
}

void ChangeDetector::follow(double dt_s) {
  if (!(dt_s > 0.0)) return;
  const double a = std::min(1.0, dt_s / kLongRunS);
  long_level_ += a * (std::min(level_, cap_) - long_level_);
}

}  // namespace phasecast
