// The forecast (paper section 3.3).
#include "phasecast/estimator/forecaster.h"

#include <algorithm>
#include <cmath>

#include "../kernel.h"

namespace phasecast {

Forecaster::Forecaster(std::shared_ptr<const BasisTable> table, ProcessNoise q, double unseen_shrink)
    : table_(std::move(table)), q_(q), unseen_shrink_(static_cast<float>(unseen_shrink)) {
  const int D = table_->channels();
  for (Eigen::VectorXf* v : {&b_f_, &r_eff_f_, &resid_f_, &now_f_, &shrink_f_}) v->resize(D);
}

/// One forecast step in one pass over the channels: mu (the style mean M w on entry)
/// gets the offset b, the cycle memory's pull and the carried residual beta e;
/// sd = sqrt(noise + latent + dmu^2 P_phiphi), the noise r_keep r (what the carry leaves
/// of the forecast's own noise) but at least (1 - g) r_young (the model-only R, where the
/// memory's trust g in this phase is low). Then the move from the current pose `now`,
/// m = mu - now, is taken back by shrink (1 - g) sd^2 / (sd^2 + m^2) (shrink 0 where the
/// channel is not observed: EstimatorConfig::unseen_shrink).
PHASECAST_HOT_KERNEL void Forecaster::step(int D, const float* __restrict b, const CycleCell& cell, float beta,
                                                   const float* __restrict res, const float* __restrict r, float r_keep,
                                                   const float* __restrict r_young, float latent,
                                                   const float* __restrict dmu, float p_phi,
                                                   const float* __restrict now, const float* __restrict shrink,
                                                   float* __restrict mu, float* __restrict sd) {
  const float* __restrict gm0 = cell.gm0;  // restrict copies: the loop vectorises
  const float* __restrict gm1 = cell.gm1;
  const float* __restrict g0 = cell.g0;
  const float* __restrict g1 = cell.g1;
  const float f = cell.frac;
  for (int d = 0; d < D; ++d) {
    const float g = g0[d] + f * (g1[d] - g0[d]);  // the memory's trust in this phase (pulled's, after CSE)
    const float m = pulled(mu[d] + b[d], gm0[d], gm1[d], g0[d], g1[d], f) + beta * res[d];
    // Where the memory does not know this phase yet the forecast is the model's own pose
    // (a new person's first cycle), so its noise is the model-only R there.
    const float noise = std::max(r_keep * r[d], (1.0f - g) * r_young[d]);
    const float var = noise + latent + dmu[d] * dmu[d] * p_phi;
    // That pose is a guess: the move it makes, stated with a wide spread, is partly no
    // move (a shrinkage of the move towards 0 as its signal-to-noise ratio falls).
    const float move = m - now[d];
    mu[d] = m - shrink[d] * (1.0f - g) * move * var / (var + move * move);
    sd[d] = std::sqrt(var);
  }
}

void Forecaster::forecast(const ForecastState& s, int steps, double dt_s, Forecast& out) {
  const int D = table_->channels();
  out.dt_s = dt_s;
  out.mean.resize(D, steps);
  out.std.resize(D, steps);
  b_f_ = s.offset_deg->cast<float>();
  const bool own_noise = s.own_noise_deg2 != nullptr;
  r_eff_f_ = s.filter_r_deg2->cast<float>();
  const float* e = s.residual_deg;
  for (int d = 0; d < D; ++d) resid_f_(d) = e ? e[d] : 0.0f;
  // The current pose: a channel it does not observe is not shrunk.
  const double* latest = s.current_pose_deg;
  for (int d = 0; d < D; ++d) {
    const bool seen = std::isfinite(latest[d]);
    now_f_(d) = seen ? static_cast<float>(latest[d]) : 0.0f;
    shrink_f_(d) = seen ? unseen_shrink_ : 0.0f;
  }
  // x_{t+k|t} = A^k x_t (section 3.3) with its covariance, propagated in scalars (the
  // same recursion as PhaseEkf::predict); the std adds the phase uncertainty through
  // d mu / d phi, the GP variance and R (eq. 12).
  const Eigen::Matrix2d& P0 = s.covariance;
  double p_ww = P0(0, 0), p_wp = P0(0, 1), p_pp = P0(1, 1);
  const double dphi = s.omega_rad_s * dt_s;
  const double lag_per_step = dt_s / s.carry->frame_interval_s();  // the carry's lag, in the stream's frames
  if (dmu_steps_.cols() < steps) {  // grows once for a caller's horizon, then is reused
    dmu_steps_.resize(D, steps);
    latent_steps_.resize(steps);
  }
  table_->mean_steps(s.phase_rad, dphi, steps, *s.style, out.mean.data(), dmu_steps_.data(), latent_steps_.data());
  // Locals, not the state's fields: the stores into `out` cannot alias them.
  const double phase = s.phase_rad, q_phase = q_.q_phase, q_omega = q_.q_omega;
  const CycleMemory& memory = *s.memory;
  const ResidualCarry& carry = *s.carry;
  const float* noise = own_noise ? s.own_noise_deg2 : r_eff_f_.data();
  const float* held = s.held_deg;
  const float hold = s.hold_weight;
  for (int k = 0; k < steps; ++k) {
    p_pp += dt_s * (2.0 * p_wp + dt_s * p_ww) + q_phase * dt_s;
    p_wp += dt_s * p_ww;
    p_ww += q_omega * dt_s;
    const double phi = phase + dphi * (k + 1);
    float* mean = out.mean.col(k).data();
    const auto latent = static_cast<float>(latent_steps_(k));
    const auto p_phi = static_cast<float>(p_pp);
    float* sd = out.std.col(k).data();
    const float beta = carry.carry((k + 1) * lag_per_step);
    // The carry forecasts beta_k of the residual k steps on, so 1 - beta_k^2 of its
    // variance is left (beta_k is its lag-k correlation: the carry's regression).
    const float keep = own_noise && e ? 1.0f - beta * beta : 1.0f;
    step(D, b_f_.data(), memory.cell(phi), beta, resid_f_.data(), noise, keep, r_eff_f_.data(), latent,
         dmu_steps_.col(k).data(), p_phi, now_f_.data(), shrink_f_.data(), mean, sd);
    if (hold > 0.0f && held) {  // towards the pose held now (observed channels)
      for (int d = 0; d < D; ++d)
        if (std::isfinite(held[d])) mean[d] += hold * (held[d] - mean[d]);
    }
  }
}

}  // namespace phasecast
