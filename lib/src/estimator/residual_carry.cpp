#include "phasecast/estimator/residual_carry.h"

#include <algorithm>
#include <cmath>

#include "../kernel.h"
#include "phasecast/constants.h"

namespace phasecast {

namespace {

/// The lags of the carry: horizon_s at up to kHistoryRateHz (at 60 the latest 30 are learned).
int max_lags(const CarryConfig& c) { return std::max(1, static_cast<int>(std::ceil(c.horizon_s * kHistoryRateHz))); }

/// The carry's regression for a new residual e_t (column `next` of the D x H ring `hist`):
/// its |e|^2 into norm2, and for lags k = 1..lags the discounted sums of e_{t-k} . e_t
/// and |e_{t-k}|^2 and beta_k = xy / xx, clamped to [-1, 1]. The ring's lag dot products
/// are most of the update's residual work, so they run at the kernels' width.
PHASECAST_HOT_KERNEL void carry_sums(int D, int lags, int H, int next, double keep, const float* __restrict hist,
                                     double* __restrict norm2, double* __restrict xy, double* __restrict xx,
                                     double* __restrict beta) {
  const float* __restrict e = hist + static_cast<std::ptrdiff_t>(next) * D;
  norm2[next] = static_cast<double>(detail::lanes_dot(e, e, D));
  for (int k = 1; k <= lags; ++k) {
    const int past = next - k < 0 ? next - k + H : next - k;
    const float* __restrict then = hist + static_cast<std::ptrdiff_t>(past) * D;
    xy[k - 1] = keep * xy[k - 1] + static_cast<double>(detail::lanes_dot(then, e, D));
    xx[k - 1] = keep * xx[k - 1] + norm2[past];
    beta[k - 1] = xx[k - 1] > 0.0 ? std::clamp(xy[k - 1] / xx[k - 1], -1.0, 1.0) : 0.0;
  }
}

}  // namespace

ResidualCarry::ResidualCarry(int channels, const CarryConfig& config, double model_rate_hz)
    : cfg_(config),
      model_rate_hz_(model_rate_hz),
      residuals_(channels, max_lags(config) + 1),
      ring_(max_lags(config) + 1),
      norm2_(max_lags(config) + 1),
      xy_(max_lags(config)),
      xx_(max_lags(config)),
      beta_(max_lags(config)),
      recent_dt_s_(static_cast<int>(sorted_dt_s_.size())) {
  reset();
}

void ResidualCarry::reset() {
  residuals_.setZero();
  norm2_.setZero();
  xy_.setZero();
  xx_.setZero();
  beta_.setZero();
  ring_.clear();
  recent_dt_s_.clear();
  note_interval(1.0 / model_rate_hz_);  // until the stream shows its own
}

void ResidualCarry::note_interval(double dt_s) {
  recent_dt_s_.push(dt_s);
  const auto held = recent_dt_s_.held();
  const int m = static_cast<int>(held.size());
  std::copy(held.begin(), held.end(), sorted_dt_s_.data());
  std::nth_element(sorted_dt_s_.data(), sorted_dt_s_.data() + m / 2, sorted_dt_s_.data() + m);
  frame_dt_s_ = sorted_dt_s_(m / 2);
  lags_ = std::clamp(static_cast<int>(std::ceil(cfg_.horizon_s / frame_dt_s_ - 1e-9)), 1,
                     static_cast<int>(beta_.size()));
}

void ResidualCarry::commit(double dt_s) {
  const double keep = std::exp(-dt_s / kMemoryS);
  carry_sums(static_cast<int>(residuals_.rows()), std::min(lags_, ring_.size()), ring_.capacity(), ring_.next(), keep,
             residuals_.data(), norm2_.data(), xy_.data(), xx_.data(), beta_.data());
  ring_.push();
}

float ResidualCarry::carry(double lag) const {
  if (lag > lags_ + 1e-6) return 0.0f;
  lag = std::min(lag, static_cast<double>(lags_));
  const int i = static_cast<int>(lag);
  const double lo = i == 0 ? 1.0 : beta_(i - 1), hi = i < lags_ ? beta_(i) : 0.0;
  return static_cast<float>(lo + (lag - i) * (hi - lo));
}

}  // namespace phasecast
