#include "phasecast/estimator/hold_fallback.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace phasecast {

HoldFallback::HoldFallback(int channels, const HoldConfig& config)
    : cfg_(config),
      model_(channels, kPredictions),
      frame_(channels, kPredictions),
      target_s_(kPredictions),
      ring_(kPredictions) {
  reset();
}

void HoldFallback::reset() {
  target_s_.setConstant(-std::numeric_limits<double>::infinity());
  frame_.setConstant(std::numeric_limits<float>::quiet_NaN());
  ring_.clear();
  scores_ = 0;
  score_model_ = score_hold_ = 0.0;
  weight_ = 0.0f;
  still_t_s_ = -std::numeric_limits<double>::infinity();
}

void HoldFallback::score(double t_s, double dt_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  // Score the two predictions made for this frame h ago: the model's and the held pose.
  if (dt_s > 0.0) {
    for (int back = 1; back <= kPredictions; ++back) {
      const int k = ring_.back(back);
      if (std::abs(target_s_(k) - t_s) > 0.5 * dt_s) continue;
      double em = 0.0, eh = 0.0;
      int n = 0;
      for (Eigen::Index d = 0; d < y.size(); ++d) {
        const float then = frame_(d, k);
        if (!std::isfinite(y(d)) || !std::isfinite(then)) continue;
        const double model_error = model_(d, k) - y(d), hold_error = then - y(d);
        em += model_error * model_error;
        eh += hold_error * hold_error;
        ++n;
      }
      if (n > 0) {
        const double a = scores_ == 0 ? 1.0 : std::min(1.0, dt_s / cfg_.memory_s);
        score_model_ += a * (em / n - score_model_);
        score_hold_ += a * (eh / n - score_hold_);
        ++scores_;
      }
      break;
    }
  }
  // The share of the held pose: 1 / (1 + r^-4) with r = model / hold error (half each
  // when they predict equally well, under 6 % while the model is twice as good), times
  // how still the stream is: 1 / (1 + (hold error / still^2)^2), near 1 while the pose
  // has moved less than kStillDeg RMS over h, near 0 in a walk (10-20 deg). A model that
  // is merely young (its first forecasts are poor) is not replaced by it.
  if (scores_ >= 3) {
    const double r = score_model_ / std::max(score_hold_, 1e-6);
    const double still = score_hold_ / (kStillDeg * kStillDeg);
    const double share = 1.0 / (1.0 + 1.0 / (r * r * r * r)) / (1.0 + still * still);
    weight_ = share < 1e-3 ? 0.0f : static_cast<float>(share);  // none while it is negligible
    if (weight_ >= 0.5f) still_t_s_ = t_s;
  }
}

void HoldFallback::remember(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  const int slot = ring_.push();
  frame_.col(slot) = y.cast<float>();
  target_s_(slot) = t_s + kScoreS;
}

}  // namespace phasecast
