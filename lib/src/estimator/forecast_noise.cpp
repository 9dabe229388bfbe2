#include "phasecast/estimator/forecast_noise.h"

#include <algorithm>
#include <cmath>

#include "../kernel.h"

namespace phasecast {

namespace {

/// The forecast's noise r (D, deg^2; n its weight) after a frame (seen, y0: see above):
/// each observed channel's miss by p = mu + (gm - g mu) (the memory's pull: gm = gm0 +
/// frac (gm1 - gm0), g alike), moved hold of the way to the held pose where that is known,
/// enters a discounted mean of time constant dt / a (capped at 100 r: one wild frame moves
/// it little). work: D x 2, the held pose's mask first (as the frame's is given).
PHASECAST_HOT_KERNEL void forecast_noise(int D, float a, float floor, const double* __restrict seen,
                                         const double* __restrict y0, const double* __restrict mu,
                                         const float* __restrict gm0, const float* __restrict gm1,
                                         const float* __restrict g0, const float* __restrict g1, float frac,
                                         const float* __restrict held, float hold, float* __restrict r,
                                         float* __restrict n, float* __restrict work) {
  float* __restrict hold_w = work;
  float* __restrict hold_v = work + D;
  for (int d = 0; d < D; ++d) {
    hold_w[d] = std::isfinite(held[d]) ? hold : 0.0f;
    hold_v[d] = std::isfinite(held[d]) ? held[d] : 0.0f;
  }
  for (int d = 0; d < D; ++d) {
    float p = pulled(static_cast<float>(mu[d]), gm0[d], gm1[d], g0[d], g1[d], frac);
    p += hold_w[d] * (hold_v[d] - p);
    const auto s = static_cast<float>(seen[d]);
    const float e = (static_cast<float>(y0[d]) - p) * s;
    const float target = std::min(e * e, 100.0f * r[d]);
    // A discounted mean: a / n is the frame's share while fewer than a time constant's
    // frames are in, a after; an unobserved channel's share is 0.
    const float share = a * s;
    const float weight = n[d] + share * (1.0f - n[d]);
    n[d] = weight;
    r[d] = std::max(floor, r[d] + share / weight * (target - r[d]));
  }
}

}  // namespace

ForecastNoise::ForecastNoise(int channels, double time_constant_s, double floor_deg, double model_rate_hz)
    : time_constant_s_(time_constant_s),
      floor_deg2_(floor_deg * floor_deg),
      model_rate_hz_(model_rate_hz),
      r_(channels),
      n_(channels),
      work_(channels, 2) {}

void ForecastNoise::restart(const Eigen::VectorXd& r_model_deg2) {
  r_ = r_model_deg2.cast<float>();
  n_.setConstant(time_constant_s_ > 0.0 ? static_cast<float>(1.0 / (model_rate_hz_ * time_constant_s_)) : 1.0f);
}

void ForecastNoise::update(double dt_s, const double* seen, const double* y0, const double* mu, const CycleCell& cell,
                           const float* held, float hold) {
  forecast_noise(static_cast<int>(r_.size()), static_cast<float>(std::min(1.0, dt_s / time_constant_s_)),
                 static_cast<float>(floor_deg2_), seen, y0, mu, cell.gm0, cell.gm1, cell.g0, cell.g1, cell.frac, held,
                 hold, r_.data(), n_.data(), work_.data());
}

}  // namespace phasecast
