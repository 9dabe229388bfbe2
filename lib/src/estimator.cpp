#include "phasecast/estimator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "kernel.h"
#include "phasecast/error.h"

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

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMedianAbsNormal = 0.6744897501960817;  // median of |z|, z ~ N(0, 1)

/// Pose p (degrees) pulled towards the cycle memory between two bins: p + g (T - p), with
/// g T and g linear from bin 0 (gm0, g0) to bin 1 (gm1, g1) at frac. By value, so the
/// kernels that call it on restrict-qualified rows still vectorise.
[[gnu::always_inline]] inline float pulled(float p, float gm0, float gm1, float g0, float g1, float frac) {
  const float gm = gm0 + frac * (gm1 - gm0);
  const float g = g0 + frac * (g1 - g0);
  return p + (gm - g * p);
}

/// Solve A x = rhs in place for a small square A (J x J) by Gaussian elimination with
/// partial pivoting; A is overwritten. No allocation, and at J = 4 a tenth of the cost
/// of Eigen's dynamic-size LU. Returns false if A is singular.
bool lu_solve(Eigen::MatrixXd& A, Eigen::VectorXd& x) {
  const Eigen::Index n = A.rows();
  for (Eigen::Index k = 0; k < n; ++k) {
    Eigen::Index p = k;
    for (Eigen::Index i = k + 1; i < n; ++i)
      if (std::abs(A(i, k)) > std::abs(A(p, k))) p = i;
    if (!(std::abs(A(p, k)) > 0.0)) return false;
    if (p != k) {
      A.row(p).swap(A.row(k));
      std::swap(x(p), x(k));
    }
    for (Eigen::Index i = k + 1; i < n; ++i) {
      const double f = A(i, k) / A(k, k);
      for (Eigen::Index j = k + 1; j < n; ++j) A(i, j) -= f * A(k, j);
      x(i) -= f * x(k);
    }
  }
  for (Eigen::Index i = n - 1; i >= 0; --i) {
    for (Eigen::Index j = i + 1; j < n; ++j) x(i) -= A(i, j) * x(j);
    x(i) /= A(i, i);
  }
  return true;
}
}  // namespace

inline float Estimator::CycleCell::pull(int d, float p) const { return pulled(p, gm0[d], gm1[d], g0[d], g1[d], frac); }

Preset parse_preset(const std::string& name) {
  if (name == "paper") return Preset::kPaper;
  if (name == "default" || name == "product") return Preset::kProduct;
  throw Error("unknown preset '" + name + "' (expected 'paper' or 'default')");
}

EstimatorConfig EstimatorConfig::preset(Preset p) {
  EstimatorConfig c;
  if (p == Preset::kPaper) {
    c.forgetting = 0.99;  // the paper's
    c.style_prior_at_mean = false;
    c.offsets = false;
    c.robust = false;
    c.gate_level = kInf;
    c.change_detection = false;
    c.clamp_omega = false;
    c.q_scale = c.forecast_q_scale = 1.0;
    c.r_adapt_s = c.forecast_r_s = 0.0;
    c.residual_ar = false;
    c.unseen_shrink = 0.0;
    c.cycle_memory = false;
    c.hold_fallback = false;
  }
  return c;
}

Eigen::VectorXd noise_floor_deg2(const Model& model, const EstimatorConfig& config) {
  return (model.r_deg2 * config.r_floor_scale).cwiseMax(config.r_min_deg * config.r_min_deg);
}

void EstimatorConfig::validate() const {
  auto require = [](bool ok, const char* setting, const char* range, double value) {
    if (ok) return;
    char got[32];
    std::snprintf(got, sizeof got, "%g", value);
    throw Error(std::string("estimator setting ") + setting + " must be " + range + ", got " + got);
  };
  require(forgetting > 0.0 && forgetting <= 1.0, "forgetting", "in (0, 1]", forgetting);
  require(style_prior_frames >= 0.0, "style_prior_frames", ">= 0", style_prior_frames);
  if (offsets) {
    require(offset_prior_frames > 0.0, "offset_prior_frames", "> 0 (an unobserved channel's count)",
            offset_prior_frames);
    require(snap_deg > 0.0, "snap_deg", "> 0", snap_deg);
    require(snap_frames >= 1, "snap_frames", ">= 1", snap_frames);
  }
  if (robust) require(robust_scale > 0.0, "robust_scale", "> 0", robust_scale);
  require(gate_level > 0.0, "gate_level", "> 0", gate_level);
  if (change_detection) {
    require(change_frames >= 1, "change_frames", ">= 1", change_frames);
    require(change_quantile > 0.0 && change_quantile < 1.0, "change_quantile", "in (0, 1)", change_quantile);
  }
  require(q_scale > 0.0, "q_scale", "> 0", q_scale);
  require(forecast_q_scale > 0.0, "forecast_q_scale", "> 0", forecast_q_scale);
  require(r_floor_scale > 0.0, "r_floor_scale", "> 0 (R is a divisor)", r_floor_scale);
  require(r_min_deg > 0.0, "r_min_deg", "> 0 (R is a divisor)", r_min_deg);
  require(r_adapt_s >= 0.0, "r_adapt_s", ">= 0 (0: off)", r_adapt_s);
  require(forecast_r_s >= 0.0, "forecast_r_s", ">= 0 (0: the filter's R)", forecast_r_s);
  require(unseen_shrink >= 0.0 && unseen_shrink <= 1.0, "unseen_shrink", "in [0, 1] (0: off)", unseen_shrink);
  if (cycle_memory) {
    require(cycle_bins >= 4, "cycle_bins", ">= 4", cycle_bins);
    require(cycle_memory_s > 0.0, "cycle_memory_s", "> 0", cycle_memory_s);
    require(cycle_prior_cycles > 0.0, "cycle_prior_cycles", "> 0", cycle_prior_cycles);
  }
  if (residual_ar) require(residual_horizon_s > 0.0, "residual_horizon_s", "> 0", residual_horizon_s);
  require(max_gap_s > 0.0, "max_gap_s", "> 0", max_gap_s);
  require(speed_check_s >= 0.0, "speed_check_s", ">= 0", speed_check_s);
  require(history_frames >= 1, "history_frames", ">= 1", history_frames);
  require(unstable_reinits >= 1, "unstable_reinits", ">= 1", unstable_reinits);
  require(unstable_window_s >= 0.0, "unstable_window_s", ">= 0", unstable_window_s);
  require(unstable_hold_s >= 0.0, "unstable_hold_s", ">= 0", unstable_hold_s);
  if (hold_fallback) {
    require(hold_score_s > 0.0, "hold_score_s", "> 0", hold_score_s);
    require(hold_memory_s > 0.0, "hold_memory_s", "> 0", hold_memory_s);
    require(hold_still_deg > 0.0, "hold_still_deg", "> 0", hold_still_deg);
  }
}

const char* to_string(TrackStatus s) {
  switch (s) {
    case TrackStatus::kWarming:
      return "warming";
    case TrackStatus::kTracking:
      return "tracking";
    case TrackStatus::kLost:
      return "lost";
  }
  return "lost";
}

Estimator::Estimator(std::shared_ptr<const Model> model, std::shared_ptr<const BasisTable> table,
                     const EstimatorConfig& config)
    : model_(std::move(model)), table_(std::move(table)), cfg_(config) {
  if (!model_ || !table_) throw Error("Estimator: model and basis table are required");
  D_ = model_->channel_count();
  J_ = model_->style_count();
  if (table_->channels() != D_ || table_->styles() != J_)
    throw Error("Estimator: basis table does not match the model");
  cfg_.validate();
  q_ = {model_->q_omega * cfg_.q_scale, model_->q_phase * cfg_.q_scale};
  q_forecast_ = {model_->q_omega * cfg_.forecast_q_scale, model_->q_phase * cfg_.forecast_q_scale};
  omega_lo_ = cfg_.clamp_omega ? 0.5 * model_->omega_min : -kInf;
  omega_hi_ = cfg_.clamp_omega ? 2.0 * model_->omega_max : kInf;
  omega_mean_ = 0.0;
  for (const auto& t : model_->training) omega_mean_ += kTwoPi / t.period_s;
  omega_mean_ = model_->training.empty() ? 0.5 * (model_->omega_min + model_->omega_max)
                                         : omega_mean_ / static_cast<double>(model_->training.size());
  omega_spread_ = 0.0;
  for (const auto& t : model_->training) omega_spread_ += std::pow(kTwoPi / t.period_s - omega_mean_, 2);
  omega_spread_ = model_->training.size() > 1
                      ? std::sqrt(omega_spread_ / static_cast<double>(model_->training.size() - 1))
                      : 0.25 * (model_->omega_max - model_->omega_min);
  omega_spread_ = std::max(omega_spread_, 0.1);
  // The change thresholds are stated for the median |z|; at another quantile they
  // scale like that quantile of |N(0, 1)| does.
  const double scale = abs_normal_quantile(cfg_.change_quantile) / abs_normal_quantile(0.5);
  change_floor_ = cfg_.change_floor * scale;
  change_cap_ = cfg_.gate_level * scale;
  change_start_ = scale;
  // The ring also holds speed_check_s of frames at up to 120 frames per second (faster
  // streams check a shorter past: 0.3 s at 240).
  const int H = std::max({1, cfg_.history_frames, static_cast<int>(std::ceil(120.0 * cfg_.speed_check_s))});
  hist_y_.resize(D_, H);
  hist_t_.resize(H);
  hist_phi_ = Eigen::VectorXd::Constant(H, kNaN);
  recent_levels_.resize(std::max(1, cfg_.change_frames));
  sorted_levels_.resize(recent_levels_.size());
  reinit_times_.resize(cfg_.unstable_reinits);
  constexpr int kHeld = 32;  // predictions kept: h = 0.2 s at up to 150 frames per second
  held_model_.resize(D_, kHeld);
  held_frame_.resize(D_, kHeld);
  held_target_.resize(kHeld);
  M_.resize(D_, J_);
  mu_.resize(D_);
  dmu_.resize(D_);
  r_.resize(D_);
  rinv_.resize(D_);
  filter_rinv_.resize(D_);
  weight_.resize(D_);
  z_.resize(D_);
  sorted_.resize(D_);
  solve_.resize(J_, J_);
  zero_style_ = Eigen::VectorXd::Zero(J_);
  mw_.resize(D_);
  e_.resize(D_);
  inlier_.resize(D_);
  lm_.resize(D_, J_);
  resid_f_.resize(D_);
  b_f_.resize(D_);
  now_f_.resize(D_);
  shrink_f_.resize(D_);
  r_eff_f_.resize(D_);
  seen_.resize(D_);
  y0_.resize(D_);
  forecast_noise_work_.resize(D_, 2);
  wsol_.resize(J_);
  G_.resize(J_, J_);
  g_.resize(J_);
  b_sum_.resize(D_);
  b_count_.resize(D_);
  b_basis_.resize(D_, J_);
  b_weighted_.resize(D_, J_);
  b_scaled_.resize(D_, J_);
  b_wsum_.resize(D_);
  b_wcount_.resize(D_);
  b_lambda_.resize(D_);
  b_wysum_.resize(D_);
  b_prior_.resize(D_);
  b_cross_.resize(D_, J_);
  b_rhs_.resize(D_);
  b_keep_.resize(D_);
  b_add_.resize(D_);
  b_y_.resize(D_);
  b_inv_n_.resize(D_);
  snap_run_ = Eigen::VectorXd::Zero(D_);
  spike_run_ = Eigen::VectorXd::Zero(D_);
  const int B = std::max(4, cfg_.cycle_bins);
  cyc_mean_.resize(D_, B);
  cyc_gain_.resize(D_, B);
  cyc_time_.resize(B);
  cyc_f_.resize(D_);
  cyc_y_.resize(D_);
  cyc_seen_.resize(D_);
  cyc_pend_n_.resize(D_, 2);
  cyc_pend_s_.resize(D_, 2);
  r_floor_ = noise_floor_deg2(*model_, cfg_);
  reset();
}

void Estimator::reset() {
  initialised_ = false;
  t_ = t_init_ = t_start_ = 0.0;
  frames_ = 0;
  w_ = model_->mean_style;
  b_ = Eigen::VectorXd::Zero(D_);
  snap_run_.setZero();
  spike_run_.setZero();
  b_count_ = Eigen::VectorXd::Constant(D_, cfg_.offset_prior_frames);
  // The carry's lags at up to 120 frames per second (at 60 the latest 30 are learned).
  const int L = std::max(1, static_cast<int>(std::ceil(cfg_.residual_horizon_s * 120.0)));
  resid_hist_ = Eigen::MatrixXf::Zero(D_, L + 1);
  resid_norm2_ = Eigen::VectorXd::Zero(resid_hist_.cols());
  resid_xy_ = resid_xx_ = beta_ = Eigen::VectorXd::Zero(L);
  resid_count_ = resid_next_ = 0;
  dt_count_ = 0;
  note_interval(1.0 / model_->rate_hz);  // until the stream shows its own
  r_eff_ = r_floor_;
  restart_forecast_noise();
  fit_rms_ = last_level_ = 0.0;
  rejected_run_ = 0;
  implausible_run_ = 0;
  recent_count_ = 0;
  long_level_ = change_start_;
  hist_count_ = hist_next_ = 0;
  reinit_count_ = 0;
  held_target_.setConstant(-kInf);
  held_frame_.setConstant(std::numeric_limits<float>::quiet_NaN());
  held_next_ = scores_ = 0;
  score_model_ = score_hold_ = 0.0;
  hold_weight_ = 0.0f;
  still_t_ = -kInf;
  clear_cycle_memory();
  ekf_.reset(omega_mean_, 0.0, Eigen::Matrix2d::Identity());
  restart_statistics();
}

void Estimator::restart_statistics() {
  G_.setZero();
  g_.setZero();
  b_count_ = Eigen::VectorXd::Constant(D_, cfg_.offset_prior_frames);
  b_sum_ = b_.cwiseProduct(b_count_);  // the offsets carry over (a person's calibration)
  b_basis_.setZero();
  b_weighted_.setZero();
  b_wsum_.setZero();
  b_wcount_.setZero();
  b_wysum_.setZero();
  b_prior_.setConstant(cfg_.offset_prior_frames);
  w_ = model_->mean_style;
}

void Estimator::forget_the_person() {
  if (cfg_.reset_offsets_on_change) {  // it may be a new person: offsets and noise differ
    b_.setZero();
    r_eff_ = r_floor_;
    restart_forecast_noise();
  }
  restart_statistics();
}

void Estimator::note_reinit(double t_s) {
  reinit_times_(reinit_count_ % reinit_times_.size()) = t_s;
  ++reinit_count_;
}

bool Estimator::unstable() const {
  const auto n = static_cast<int>(reinit_times_.size());
  if (reinit_count_ < n) return false;
  const double oldest = reinit_times_(reinit_count_ % n), newest = reinit_times_((reinit_count_ - 1) % n);
  return newest - oldest <= cfg_.unstable_window_s && t_ - newest <= cfg_.unstable_hold_s;
}

TrackStatus Estimator::status() const {
  // Re-initialised again and again: whatever the warm-up says, the track is not locked.
  if (unstable()) return TrackStatus::kLost;
  if (!initialised_ || t_ - t_init_ < cfg_.warmup_s) return TrackStatus::kWarming;
  if (rejected_run_ > 0 || last_level_ > cfg_.gate_level) return TrackStatus::kLost;
  return TrackStatus::kTracking;
}

double Estimator::robust_cost(double phi, const Eigen::Ref<const Eigen::VectorXd>& y) {
  table_->mean(phi, w_, mu_, dmu_);
  double cost = 0.0;
  const double c2 = cfg_.robust_scale * cfg_.robust_scale;
  for (int d = 0; d < D_; ++d) {
    if (!std::isfinite(y(d))) continue;
    const double e = y(d) - mu_(d) - b_(d);
    const double z2 = e * e / r_eff_(d);
    cost += cfg_.robust ? std::log1p(z2 / c2) : z2;
  }
  return cost;
}

double Estimator::track_cost(double t_s, double phi, double omega, int frames, bool as_run) {
  double cost = 0.0;
  for (int back = 1; back <= frames; ++back) {  // the most recent frames
    const int k = hist_back(back);
    const bool ran = as_run && std::isfinite(hist_phi_(k)) && hist_t_(k) >= t_init_;
    cost += robust_cost(ran ? hist_phi_(k) : phi - omega * (t_s - hist_t_(k)), hist_y_.col(k));
  }
  return cost;
}

int Estimator::frames_within(double t_s, double seconds) const {
  int n = 0;
  while (n < hist_count_ && t_s - hist_t_(hist_back(n + 1)) <= seconds) ++n;
  return n;
}

double Estimator::grid_search(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent, double omega_lo,
                              double omega_hi, int speeds, double& best_phi, double& best_omega) {
  const int P = std::max(8, cfg_.init_phases);
  const int frames = std::min(recent, hist_count_);
  const int S = frames >= 3 ? std::max(1, speeds) : 1;
  double best = kInf;
  best_phi = 0.0;
  best_omega = omega_mean_;
  for (int si = 0; si < S; ++si) {
    const double omega = S == 1 ? omega_mean_ : omega_lo + (omega_hi - omega_lo) * si / (S - 1);
    for (int pi = 0; pi < P; ++pi) {
      const double phi = kTwoPi * pi / P;
      const double cost = S == 1 ? robust_cost(phi, y) : track_cost(t_s, phi, omega, frames);
      if (cost < best) {
        best = cost;
        best_phi = phi;
        best_omega = omega;
      }
    }
  }
  return best;
}

void Estimator::initialise(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent) {
  // Grid search (beyond the paper): the EKF is a single Gaussian and walking is nearly
  // symmetric, so a wrong start converges to the wrong half-cycle. Score a phase grid
  // against the current frame, or a phase x speed grid (the training's speeds) against
  // the recent frames.
  double phi = 0.0, omega = 0.0;
  grid_search(t_s, y, recent, model_->omega_min, model_->omega_max, cfg_.init_speeds, phi, omega);
  start_track(t_s, phi, omega);
}

void Estimator::start_track(double t_s, double phi, double omega) {
  const double sd_omega = cfg_.init_omega_sd > 0.0 ? cfg_.init_omega_sd : omega_spread_;
  const double sd_phi = 2.0 * kTwoPi / std::max(8, cfg_.init_phases);
  ekf_.reset(omega, phi, Eigen::Vector2d(sd_omega * sd_omega, sd_phi * sd_phi).asDiagonal());
  initialised_ = true;
  t_init_ = t_s;
  if (hist_count_ > 0 && hist_t_(hist_back(1)) == t_s) hist_phi_(hist_back(1)) = phi;  // this frame is the new track's
  resid_count_ = 0;  // residuals from before are not this track's
  clear_cycle_memory();
  recent_count_ = 0;
  rejected_run_ = 0;
  speed_kept_t_ = -kInf;
}

namespace {

/// The frame's residuals r = y - mu and normalised residuals z = r / sqrt(R + dmu^2 P_phiphi)
/// (both 0 for a channel not observed, y NaN) over the D channels, branch-free so that the
/// square roots and divisions run at the kernels' width. Returns sum r^2.
/// The frame y as 0 / 1 weights (seen) and values with the unobserved ones at 0 (y0): the
/// kernels below take these, not y, because GCC vectorises a loop that selects on
/// isfinite only when the selected values are stored, not computed with (it turns such a
/// select into a branch, and IEEE traps forbid speculating arithmetic across it).
PHASECAST_HOT_KERNEL void observed(int D, const double* __restrict y, double* __restrict seen, double* __restrict y0) {
  for (int d = 0; d < D; ++d) {
    seen[d] = std::isfinite(y[d]) ? 1.0 : 0.0;
    y0[d] = std::isfinite(y[d]) ? y[d] : 0.0;
  }
}

/// Residuals r = y - mu (0 where unobserved) and z = r / sqrt(R + dmu^2 P_phiphi); returns |r|^2.
PHASECAST_HOT_KERNEL double residuals(int D, double p_phi, const double* __restrict seen, const double* __restrict y0,
                                      const double* __restrict mu, const double* __restrict dmu,
                                      const double* __restrict r_eff, double* __restrict r, double* __restrict z) {
  for (int d = 0; d < D; ++d) {
    const double rv = (y0[d] - mu[d]) * seen[d];
    r[d] = rv;
    z[d] = rv / std::sqrt(r_eff[d] + dmu[d] * dmu[d] * p_phi);
  }
  return detail::lanes_dot(r, r, D);
}

/// The Cauchy weights 1 / (1 + z^2 / c^2) (inv_c2 = 1 / c^2; 0: no down-weighting), 0 for
/// a channel not observed, and the frame's precision weight / R.
PHASECAST_HOT_KERNEL void robust_precision(int D, double inv_c2, const double* __restrict seen,
                                           const double* __restrict z, const double* __restrict r_eff,
                                           double* __restrict weight, double* __restrict rinv) {
  for (int d = 0; d < D; ++d) {
    const double w = seen[d] / (1.0 + z[d] * z[d] * inv_c2);
    weight[d] = w;
    rinv[d] = w / r_eff[d];
  }
}

}  // namespace

double Estimator::linearise(const Eigen::Ref<const Eigen::VectorXd>& y, double info) {
  observed(D_, y.data(), seen_.data(), y0_.data());  // the M-step reads them too
  table_->mean(ekf_.phase(), w_, mu_, dmu_);
  mu_ += b_;
  const double ss = residuals(D_, ekf_.covariance()(1, 1), seen_.data(), y0_.data(), mu_.data(), dmu_.data(),
                              r_eff_.data(), r_.data(), z_.data());
  int n = 0;
  for (int d = 0; d < D_; ++d)
    if (std::isfinite(y(d))) sorted_(n++) = std::abs(z_(d));
  std::nth_element(sorted_.data(), sorted_.data() + n / 2, sorted_.data() + n);
  fit_rms_ = std::sqrt(ss / n);
  const double median = sorted_(n / 2);
  // The Cauchy scale is in standard deviations of the frame's own spread when that is
  // wider than R says (median |z| / 0.6745, the MAD's: 1 for N(0, 1)): a channel is
  // an outlier among the others, not merely far from a state still far off. Against R
  // alone, a track that starts off (a new person, the phase 0.4 rad out) down-weighted
  // exactly the channels that showed it and locked onto the wrong speed for seconds.
  const double scale = cfg_.robust_scale * std::max(1.0, median / kMedianAbsNormal);
  const double c2 = scale * scale;
  // The frame's precision (the filter's is info times it): Cauchy weights / R, 0 unobserved.
  robust_precision(D_, cfg_.robust ? 1.0 / c2 : 0.0, seen_.data(), z_.data(), r_eff_.data(), weight_.data(),
                   rinv_.data());
  if (info < 1.0) filter_rinv_.noalias() = info * rinv_;
  // The change statistic: a higher quantile, which sees a change confined to a subset
  // of the channels (walk -> run moves mostly the legs) yet ignores a few bad ones.
  const int q = std::clamp(static_cast<int>(cfg_.change_quantile * n), n / 2, n - 1);
  std::nth_element(sorted_.data() + n / 2, sorted_.data() + q, sorted_.data() + n);
  change_level_ = sorted_(q);
  return median;
}

bool Estimator::change_detected() {
  const int F = static_cast<int>(recent_levels_.size());
  recent_levels_(recent_count_ % F) = change_level_;
  ++recent_count_;
  if (recent_count_ < F) return false;
  sorted_levels_ = recent_levels_;  // (not sorted_: change_frames may exceed D)
  std::nth_element(sorted_levels_.data(), sorted_levels_.data() + F / 2, sorted_levels_.data() + F);
  const double short_level = sorted_levels_(F / 2);
  return short_level > change_floor_ && short_level > cfg_.change_ratio * long_level_;
}

UpdateResult Estimator::update(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  if (y.size() != D_)
    throw Error("Estimator::update: frame has " + std::to_string(y.size()) + " channels, the model " +
                std::to_string(D_));
  if (!std::isfinite(t_s)) throw Error("Estimator::update: time is not finite");
  if (initialised_ && !(t_s > t_))
    throw Error("Estimator::update: time must increase (" + std::to_string(t_s) + " s after " + std::to_string(t_) +
                " s)");
  UpdateResult res;
  res.observed = static_cast<int>(y.array().isFinite().count());

  // Keep the frame for a later re-initialisation (only frames that observe something).
  if (res.observed > 0) {
    hist_y_.col(hist_next_) = y;
    hist_t_(hist_next_) = t_s;
    hist_phi_(hist_next_) = kNaN;  // the filter's phase, once the update has run
    hist_next_ = (hist_next_ + 1) % static_cast<int>(hist_t_.size());
    hist_count_ = std::min(hist_count_ + 1, static_cast<int>(hist_t_.size()));
  }

  const bool gap = initialised_ && t_s - t_ > cfg_.max_gap_s;
  if (!initialised_ || gap) {
    if (res.observed == 0) {  // nothing to start from: stay uninitialised
      t_ = t_s;
      ++frames_;
      return res;
    }
    if (gap) restart_statistics();
    initialise(t_s, y, 1);
    t_start_ = t_s;
    res.initialised = true;
  } else {
    ekf_.predict(t_s - t_, q_);
  }
  const double dt = res.initialised ? 0.0 : t_s - t_;
  // The frame counts u frames at the model's rate in the M-step's statistics (lambda^u
  // and u times its terms), so a stream at 30 or 120 frames per second learns as fast in
  // seconds; a frame after a gap counts at most 4. In the filter it counts min(u, 1): the
  // model's error is correlated over far longer than a frame, so a stream at 120 frames
  // per second carries no more information per second than one at 60 (R was fitted at
  // the model's rate), and a frame after a drop carries no more than one frame's.
  // Leave-one-subject-out at 30 / 60 / 120 Hz: 4.35 / 4.46 / 4.46 deg, against 4.50 /
  // 4.46 / 5.04 with every frame counted as one.
  const double u = dt > 0.0 ? std::min(4.0, dt * model_->rate_hz) : 1.0, info = std::min(1.0, u);
  t_ = t_s;
  ++frames_;
  if (res.observed == 0) return res;  // prediction only

  double level = linearise(y, info);

  // Change detection (ALGORITHM.md 5): short-term median level against its long-run value.
  // Not while warming up: the level is still settling from the initialisation.
  if (cfg_.change_detection && !res.initialised && t_s - t_init_ >= cfg_.warmup_s && change_detected()) {
    forget_the_person();
    initialise(t_s, y, cfg_.change_frames);  // the frames since the change
    note_reinit(t_s);
    res.change = res.initialised = true;
    level = linearise(y, info);
  }
  res.level = last_level_ = level;

  if (level > cfg_.gate_level && !res.initialised) {
    ++rejected_run_;  // a corrupt frame: do not let it move the phase or the style
    return res;
  }
  rejected_run_ = 0;
  const double phi_prior = ekf_.phase();
  ekf_.correct(r_, dmu_, info < 1.0 ? filter_rinv_ : rinv_);
  if (cfg_.clamp_omega) ekf_.clamp_omega(omega_lo_, omega_hi_);
  res.accepted = true;
  hist_phi_(hist_back(1)) = ekf_.phase();  // the frame went in
  // A track whose speed leaves the range seen in training has lost lock (a plateau of
  // poorly modelled poses dragged omega away): re-acquire phase and speed on the
  // recent frames, keeping the style and the offsets.
  if (cfg_.relock && !res.initialised && relock(t_s, y)) res.initialised = res.relocked = true;
  if (dt > 0.0 && cfg_.long_run_s > 0.0) {
    const double a = std::min(1.0, dt / cfg_.long_run_s);
    long_level_ += a * (std::min(change_level_, change_cap_) - long_level_);
  }
  if (cfg_.r_adapt_s > 0.0 && dt > 0.0) {
    // On-line R (ALGORITHM.md 5, calibration): the training R is too small for new
    // people; follow the squared innovations, floored at the training R.
    const double a = std::min(1.0, dt / cfg_.r_adapt_s);
    const auto target = r_.array().square().min(100.0 * r_eff_.array());  // one wild frame moves it little
    r_eff_ = y.array().isFinite().select(r_floor_.array().max(r_eff_.array() + a * (target - r_eff_.array())),
                                         r_eff_.array());
  }
  if (cfg_.forecast_r_s > 0.0 && dt > 0.0 && !res.initialised) update_forecast_noise(phi_prior, dt);
  if (dt > 0.0) note_interval(dt);
  if (cfg_.adapt) m_step(y, u);
  if (cfg_.residual_ar || cfg_.cycle_memory) update_residual(y, dt);
  if (cfg_.hold_fallback) arbitrate(t_s, dt, y);
  return res;
}

bool Estimator::relock(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  const bool implausible = (ekf_.omega() < 0.75 * model_->omega_min || ekf_.omega() > 1.33 * model_->omega_max) &&
                           !(t_s - speed_kept_t_ < cfg_.speed_check_s);
  implausible_run_ = implausible ? implausible_run_ + 1 : 0;
  if (implausible_run_ < 3 || hist_count_ < cfg_.history_frames) return false;
  implausible_run_ = 0;
  // Re-acquire on the training's speeds (0.2 s of frames cannot tell a walk from one at
  // half its speed), unless the track explains the frames better: a person slower or
  // faster than anyone in training is real, and re-acquiring them at the training's
  // slowest, from where the filter drifted back down and relocked again, went on for
  // ever (12_01 at 0.6x its speed: 42 relocks in 7 s). The track is kept only if it is
  // better both on the search's frames (a person who stood and walks on: the stand's
  // track fits the stand) and over speed_check_s (over 0.2 s a track whose speed a
  // plateau of poses has dragged towards 0 fits as well). The track is scored at the
  // phases the filter had, frame by frame, not on a line of its current speed: a
  // person's speed varies within the cycle, and the line lost to a fresh candidate once
  // a cycle (12_01 at 0.6x, with the filter's Q halved: 6 re-initialisations, 5.26 deg;
  // scored as run: 4, 3.96).
  double phi = 0.0, omega = 0.0;
  grid_search(t_s, y, cfg_.history_frames, model_->omega_min, model_->omega_max, cfg_.init_speeds, phi, omega);
  auto better = [&](int frames) {  // the re-acquired lock explains the latest frames better
    return track_cost(t_s, phi, omega, frames) < track_cost(t_s, ekf_.phase(), ekf_.omega(), frames, true);
  };
  const int check = frames_within(t_s, cfg_.speed_check_s);
  // A shorter past (a track's first 0.6 s) cannot vouch for an odd speed. Nor can a pose
  // held still (the hold fallback forecasts it) or the start of walking again: the past
  // that vouches must have been moving throughout. Until then the track is re-acquired
  // as before (`lost` while that keeps failing).
  const bool vouched =
      (check < hist_count_ || t_s - t_init_ >= cfg_.speed_check_s) && t_s - still_t_ >= cfg_.speed_check_s;
  if (vouched && !better(cfg_.history_frames) && !better(check)) {
    speed_kept_t_ = t_s;  // this person's speed; looked at again after speed_check_s
    return false;
  }
  // Relocks that keep failing on a track that had been going (a person who stood still
  // and walks on): the style and offsets learned meanwhile are the stand's, so start
  // them afresh, as a detected change does. Not in a stream's first seconds, where a few
  // relocks are the normal search and what was learned helps.
  if (unstable() && t_s - t_start_ > cfg_.unstable_window_s) forget_the_person();
  start_track(t_s, phi, omega);
  note_reinit(t_s);
  return true;
}

void Estimator::arbitrate(double t_s, double dt, const Eigen::Ref<const Eigen::VectorXd>& y) {
  // Score the two predictions made for this frame h ago: the model's and the held pose.
  const int P = static_cast<int>(held_target_.size());
  if (dt > 0.0) {
    for (int back = 1; back <= P; ++back) {
      const int k = (held_next_ - back + P) % P;
      if (std::abs(held_target_(k) - t_s) > 0.5 * dt) continue;
      double em = 0.0, eh = 0.0;
      int n = 0;
      for (int d = 0; d < D_; ++d) {
        const float then = held_frame_(d, k);
        if (!std::isfinite(y(d)) || !std::isfinite(then)) continue;
        const double model_error = held_model_(d, k) - y(d), hold_error = then - y(d);
        em += model_error * model_error;
        eh += hold_error * hold_error;
        ++n;
      }
      if (n > 0) {
        const double a = scores_ == 0 ? 1.0 : std::min(1.0, dt / cfg_.hold_memory_s);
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
  // has moved less than `hold_still_deg` RMS over h, near 0 in a walk (10-20 deg). A
  // model that is merely young (its first forecasts are poor) is not replaced by it.
  if (scores_ >= 3) {
    const double r = score_model_ / std::max(score_hold_, 1e-6);
    const double still = score_hold_ / (cfg_.hold_still_deg * cfg_.hold_still_deg);
    const double share = 1.0 / (1.0 + 1.0 / (r * r * r * r)) / (1.0 + still * still);
    hold_weight_ = share < 1e-3 ? 0.0f : static_cast<float>(share);  // none while it is negligible
    if (hold_weight_ >= 0.5f) still_t_ = t_s;
  }
  // Predict t + h from the state just updated (as the forecast's step at h would).
  const double h = cfg_.hold_score_s;
  table_->mean(ekf_.phase() + ekf_.omega() * h, w_, mu_, dmu_);
  const CycleCell cell = cycle_cell(ekf_.phase() + ekf_.omega() * h);
  for (int d = 0; d < D_; ++d) {
    const auto p = static_cast<float>(mu_(d) + b_(d));
    held_model_(d, held_next_) = cfg_.cycle_memory ? cell.pull(d, p) : p;
    held_frame_(d, held_next_) = static_cast<float>(y(d));
  }
  held_target_(held_next_) = t_s + h;
  held_next_ = (held_next_ + 1) % P;
}

namespace {
/// The bins of phase phi (any phase) on a circle of B bins. Inline: every forecast step
/// reads one.
struct Bin {
  int i, next;  //< the bins either side, next = i + 1 mod B
  float frac;   //< from i to next, [0, 1)
};
[[gnu::always_inline]] inline Bin bin_of(double phi, int B) {
  const double x = wrap_phase(phi) * (B / kTwoPi);
  const int i = std::min(static_cast<int>(x), B - 1);
  return {i, i + 1 == B ? 0 : i + 1, static_cast<float>(x - i)};
}
}  // namespace

[[gnu::always_inline]] inline Estimator::CycleCell Estimator::cycle_cell(double phi) const {
  const int B = static_cast<int>(cyc_time_.size());
  const Bin c = bin_of(phi, B);
  return {cyc_mean_.col(c.i).data(), cyc_mean_.col(c.next).data(), cyc_gain_.col(c.i).data(),
          cyc_gain_.col(c.next).data(), c.frac};
}

void Estimator::note_interval(double dt) {
  const int n = static_cast<int>(recent_dt_.size());
  recent_dt_(dt_count_ % n) = dt;
  ++dt_count_;
  const int m = std::min(dt_count_, n);
  sorted_dt_.head(m) = recent_dt_.head(m);
  std::nth_element(sorted_dt_.data(), sorted_dt_.data() + m / 2, sorted_dt_.data() + m);
  frame_dt_ = sorted_dt_(m / 2);
  resid_lags_ = std::clamp(static_cast<int>(std::ceil(cfg_.residual_horizon_s / frame_dt_ - 1e-9)), 1,
                           static_cast<int>(beta_.size()));
}

namespace {

/// The style's mean pose mw = M w over the D channels (M D x J column-major).
PHASECAST_HOT_KERNEL void style_mean(int D, int J, const double* __restrict M, const double* __restrict w,
                                     double* __restrict mw) {
  detail::columns_times(M, w, D, J, mw);
}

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

void Estimator::update_residual(const Eigen::Ref<const Eigen::VectorXd>& frame, double dt) {
  // A channel the robust weights have all but discarded (|z| beyond the gate: a flipped
  // or wrapped angle, a marker swap) is left out here too, as if unobserved: the carry
  // would add its jump to the next forecasts, and the memory would keep it for cycles.
  inlier_ = (frame.array().isFinite() && z_.array().abs() <= cfg_.gate_level).select(frame, kNaN);
  const Eigen::VectorXd& y = inlier_;
  // The M-step left mw_ = M(phi) w at the posterior phase and its new style; else compute it.
  if (!cfg_.adapt) {
    table_->basis(ekf_.phase(), M_);
    style_mean(D_, J_, M_.data(), w_.data(), mw_.data());
  }
  const int H = static_cast<int>(resid_hist_.cols());
  auto e = resid_hist_.col(resid_next_);
  e = y.array().isFinite().select((y - mw_ - b_).cast<float>().array(), 0.0f);
  if (cfg_.cycle_memory) {
    // The carry works on what the memory-pulled pose did not predict, read before this
    // frame goes in (else a young bin would explain the frame by itself).
    const CycleCell cell = cycle_cell(ekf_.phase());
    for (int d = 0; d < D_; ++d) cyc_f_(d) = cell.pull(d, static_cast<float>(mw_(d) + b_(d)));
    update_cycle_memory(ekf_.phase(), dt, y);
    e = y.array().isFinite().select(y.cast<float>() - cyc_f_, e);
  }
  if (!cfg_.residual_ar) return;
  const double keep = cfg_.residual_memory_s > 0.0 ? std::exp(-dt / cfg_.residual_memory_s) : 1.0;
  carry_sums(D_, std::min(resid_lags_, resid_count_), H, resid_next_, keep, resid_hist_.data(), resid_norm2_.data(),
             resid_xy_.data(), resid_xx_.data(), beta_.data());
  resid_next_ = (resid_next_ + 1) % H;
  resid_count_ = std::min(resid_count_ + 1, H);
}

void Estimator::restart_forecast_noise() {
  // The model's R, worth one frame at the model's rate: the first frames' own misses
  // replace it at once (a person unlike anyone in training misses by far more).
  r_forecast_ = r_floor_.cast<float>();
  r_forecast_n_.setConstant(
      D_, cfg_.forecast_r_s > 0.0 ? static_cast<float>(1.0 / (model_->rate_hz * cfg_.forecast_r_s)) : 1.0f);
}

namespace {

/// The forecast's noise r (D, deg^2; n its weight) after a frame (seen, y0: see observed):
/// each observed channel's miss by p = mu + (gm - g mu) (the memory's pull: gm = gm0 +
/// frac (gm1 - gm0), g alike), moved hold of the way to the held pose where that is known,
/// enters a discounted mean of time constant dt / a (capped at 100 r: one wild frame moves
/// it little). work: D x 2, the held pose's mask first (as observed does for the frame).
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

void Estimator::update_forecast_noise(double phi_prior, double dt) {
  // The forecast's spread, unlike the filter's weights, must say how far off what is
  // forecast is: the memory-pulled pose, moved towards the held pose as the forecast is.
  // Once the memory has this person's cycle that misses by far less than the model's
  // pose alone. With the filter's R the held-out people's 0.5 s band covered 91 % in
  // their first 0.4 s and 99 % after 2 s (stated sd 5.1 deg against 2.8 deg of error);
  // with this, 95-97 % throughout (README). Read at the predicted phase with the state
  // before this frame: the frame is in neither the style nor the memory yet. The carry
  // is left out here and accounted per step in forecast().
  const CycleCell cell = cycle_cell(phi_prior);  // all zero without the memory: no pull
  const int P = static_cast<int>(held_frame_.cols());
  const bool holding = cfg_.hold_fallback && hold_weight_ > 0.0f;
  forecast_noise(D_, static_cast<float>(std::min(1.0, dt / cfg_.forecast_r_s)),
                 static_cast<float>(cfg_.r_min_deg * cfg_.r_min_deg), seen_.data(), y0_.data(), mu_.data(), cell.gm0,
                 cell.gm1, cell.g0, cell.g1, cell.frac,
                 held_frame_.col((held_next_ - 1 + P) % P).data(),  // the frame before this one
                 holding ? hold_weight_ : 0.0f, r_forecast_.data(), r_forecast_n_.data(), forecast_noise_work_.data());
}

void Estimator::clear_cycle_memory() {
  cyc_mean_.setZero();
  cyc_gain_.setZero();
  // "Never visited", whatever the clock: a stream's times may start anywhere, negative
  // too (a visit time of 0 made the first decay exp(+t / tau) = inf for t < 0).
  cyc_time_.setConstant(-kInf);
  cyc_pend_bin_[0] = cyc_pend_bin_[1] = -1;
}

void Estimator::clear_cycle_memory(int channel) {
  cyc_mean_.row(channel).setZero();
  cyc_gain_.row(channel).setZero();
  cyc_pend_n_.row(channel).setZero();
  cyc_pend_s_.row(channel).setZero();
}

void Estimator::update_cycle_memory(double phi, double dt, const Eigen::Ref<const Eigen::VectorXd>& y) {
  // The two bins around phi take the frame with the linear-interpolation weights, scaled
  // by the share of a bin the phase crossed since the last frame: a bin's count is then
  // in visits (cycles), the same at 30 or 120 frames per second, slow walk or run.
  // Sums and counts are per channel, so an often-missing channel is not pulled to 0.
  // A visit goes in when the phase has left the bin's support (its two cells): a bin
  // read half-visited holds only the frames behind its centre, which pulls the next
  // forecasts back towards the current pose (a lag, worst in a new person's first cycle).
  for (int d = 0; d < D_; ++d) {
    const bool seen = std::isfinite(y(d));
    cyc_seen_(d) = seen ? 1.0f : 0.0f;
    cyc_y_(d) = seen ? static_cast<float>(y(d)) : 0.0f;
  }
  const int B = static_cast<int>(cyc_time_.size());
  const Bin c = bin_of(phi, B);
  const int bins[2] = {c.i, c.next};
  for (int s = 0; s < 2; ++s)
    if (cyc_pend_bin_[s] >= 0 && cyc_pend_bin_[s] != bins[0] && cyc_pend_bin_[s] != bins[1]) commit_visit(s);
  const auto visit = static_cast<float>(std::min(1.0, std::abs(ekf_.omega()) * dt * B / kTwoPi));
  const float weights[2] = {visit * (1.0f - c.frac), visit * c.frac};
  for (int k = 0; k < 2; ++k) {
    int s = cyc_pend_bin_[0] == bins[k] ? 0 : cyc_pend_bin_[1] == bins[k] ? 1 : cyc_pend_bin_[0] < 0 ? 0 : 1;
    if (cyc_pend_bin_[s] != bins[k]) {  // a free slot (the other holds the other bin)
      cyc_pend_bin_[s] = bins[k];
      cyc_pend_n_.col(s).setZero();
      cyc_pend_s_.col(s).setZero();
    }
    // Plain branch-free loops over the frame's mask and values (they vectorise), no Eigen
    // temporaries: nothing is allocated.
    float* __restrict n = cyc_pend_n_.col(s).data();
    float* __restrict sum = cyc_pend_s_.col(s).data();
    const float* __restrict seen = cyc_seen_.data();
    const float* __restrict value = cyc_y_.data();
    const float w = weights[k];
    for (int d = 0; d < D_; ++d) {
      n[d] += w * seen[d];
      sum[d] += w * value[d];
    }
  }
}

void Estimator::commit_visit(int slot) {
  const int b = cyc_pend_bin_[slot];
  cyc_pend_bin_[slot] = -1;
  // Both decay with the time since the bin's last visit (lazily: only visited bins).
  const auto decay = static_cast<float>(std::exp(-(t_ - cyc_time_(b)) / cfg_.cycle_memory_s));
  cyc_time_(b) = t_;
  // Only what forecasts read is stored, g = N / (N + prior) and g T = S / (N + prior);
  // the discounted count N and sum S follow from them (g < 1 since prior > 0).
  const auto prior = static_cast<float>(cfg_.cycle_prior_cycles);
  float* __restrict g = cyc_gain_.col(b).data();
  float* __restrict gm = cyc_mean_.col(b).data();
  const float* __restrict n = cyc_pend_n_.col(slot).data();
  const float* __restrict s = cyc_pend_s_.col(slot).data();
  for (int d = 0; d < D_; ++d) {
    const float count = prior * g[d] / (1.0f - g[d]);
    const float sum = gm[d] * (count + prior);
    const float new_count = decay * count + n[d];
    const float new_sum = decay * sum + s[d];
    g[d] = new_count / (new_count + prior);  // trust in the bin's mean grows with its visits
    gm[d] = new_sum / (new_count + prior);
  }
}

double Estimator::cycle_memory_weight(double phi, int channel) const {
  if (channel < 0 || channel >= D_)
    throw Error("Estimator::cycle_memory_weight: no channel " + std::to_string(channel));
  const CycleCell cell = cycle_cell(phi);
  return cell.g0[channel] + cell.frac * (cell.g1[channel] - cell.g0[channel]);
}

const float* Estimator::latest_residual() const {
  if (resid_count_ == 0) return nullptr;
  const int H = static_cast<int>(resid_hist_.cols());
  return resid_hist_.col((resid_next_ - 1 + H) % H).data();
}

namespace {

/// The offsets' per-frame sums, one pass per style component over the D channels (all
/// D x J column-major; see m_step): their sums C of u M (keep: a channel's decay, add:
/// its count this frame), the style's H of u L M (the terms of G that involve b_d,
/// forgotten as G is: every frame decays, every observed one adds; LM is the frame's
/// L M, as G takes it), C / N and A = H - Lambda C / (2 N) for the elimination.
PHASECAST_HOT_KERNEL void offset_sums(int D, int J, double lambda, double u, const double* __restrict keep,
                                      const double* __restrict add, const double* __restrict inv_n,
                                      const double* __restrict M, const double* __restrict LM,
                                      const double* __restrict Lambda, double* __restrict C, double* __restrict H,
                                      double* __restrict C_by_n, double* __restrict A) {
  for (int j = 0; j < J; ++j) {
    const double* __restrict m = M + static_cast<std::ptrdiff_t>(j) * D;
    const double* __restrict lm = LM + static_cast<std::ptrdiff_t>(j) * D;
    double* __restrict c = C + static_cast<std::ptrdiff_t>(j) * D;
    double* __restrict h = H + static_cast<std::ptrdiff_t>(j) * D;
    double* __restrict cn = C_by_n + static_cast<std::ptrdiff_t>(j) * D;
    double* __restrict a = A + static_cast<std::ptrdiff_t>(j) * D;
    for (int d = 0; d < D; ++d) {
      const double cv = keep[d] * c[d] + add[d] * m[d];
      const double hv = lambda * h[d] + u * lm[d];
      c[d] = cv;
      cn[d] = cv * inv_n[d];
      h[d] = hv;
      a[d] = hv - 0.5 * Lambda[d] * cn[d];
    }
  }
}

/// Which channels go into the offsets' sums this frame, branch-free over the D channels:
/// keep (their decay: lambda, or 1 for a channel left out), add (their count: u or 0) and
/// y clamped to within snap_deg of the offset; snap_run and spike_run count the frames a
/// channel has been off by more than snap_deg and beyond the gate (unobserved: unchanged).
/// A lone value beyond the gate (an Euler flip: 08_09's rthumb.rz has one frame at +105
/// deg among -70s) waits for the next frame to tell a spike from a shift (the flip moved
/// the offset 4.8 deg for half a second); from its second frame on a shift goes in as
/// usual. One frame moves the offset by at most snap_deg's worth: a single wild value
/// (1e6 deg) must not throw the channel's forecasts off for the frames it takes the sum
/// to forget it; a real jump that large is taken by the snap (m_step).
PHASECAST_HOT_KERNEL void offset_inputs(int D, double lambda, double u, double snap_deg, double gate,
                                        const double* __restrict seen, const double* __restrict y0,
                                        const double* __restrict mw, const double* __restrict b,
                                        const double* __restrict z, double* __restrict snap_run,
                                        double* __restrict spike_run, double* __restrict keep, double* __restrict add,
                                        double* __restrict y_clamped) {
  // On the frame's 0 / 1 mask and its values with 0 where unobserved (observed()), and
  // with the run counters as doubles (whole numbers, exact), the loop is one type and its
  // selects blend (lib/CMakeLists.txt: -fno-trapping-math), so it vectorises.
  for (int d = 0; d < D; ++d) {
    const bool on = seen[d] > 0.0;
    const double e = y0[d] - seen[d] * mw[d];  // y - M w where observed, 0 where not
    const double snap = std::abs(e - b[d]) > snap_deg ? snap_run[d] + 1.0 : 0.0;
    const double spike = std::abs(z[d]) > gate ? spike_run[d] + 1.0 : 0.0;
    snap_run[d] = on ? snap : snap_run[d];
    spike_run[d] = on ? spike : spike_run[d];
    const bool in = on && spike != 1.0;
    keep[d] = in ? lambda : 1.0;
    add[d] = in ? u : 0.0;
    y_clamped[d] = in ? mw[d] + std::clamp(e, b[d] - snap_deg, b[d] + snap_deg) : 0.0;
  }
}

/// The style's weights per channel for the offsets' elimination (see m_step), in one pass
/// over the D channels: the forgetting sums of u L, u L y and of the frames in them, the
/// prior's pseudo-frames left (keep: the offsets' decay), and Lambda = sum L (1 + K / n),
/// the prior's K pseudo-frames at the channel's mean weight sum L / n.
PHASECAST_HOT_KERNEL void elimination_weights(int D, double lambda, double u, const double* __restrict keep,
                                              const double* __restrict L, const double* __restrict Ly,
                                              double* __restrict prior, double* __restrict wsum,
                                              double* __restrict wysum, double* __restrict wcount,
                                              double* __restrict Lambda) {
  for (int d = 0; d < D; ++d) {
    prior[d] *= keep[d];
    wsum[d] = lambda * wsum[d] + u * L[d];
    wysum[d] = lambda * wysum[d] + u * Ly[d];
    wcount[d] = lambda * wcount[d] + (L[d] > 0.0 ? u : 0.0);
    Lambda[d] = wsum[d] * (1.0 + prior[d] / std::max(wcount[d], 1e-9));
  }
}

/// The style's weighted normal equations for one frame, in one kernel over the D x J basis
/// M (all column-major): mw = M w, LM = L M, Ly = L y0 (y0: the frame with 0 where
/// unobserved, where L is 0), G <- lambda G + u M^T L M (symmetric, both halves written) and
/// g <- lambda g + u M^T L y. Returns the frame's information per style component,
/// sum L M^2 / J.
PHASECAST_HOT_KERNEL double style_sums(int D, int J, double lambda, double u, const double* __restrict M,
                                       const double* __restrict w, const double* __restrict L,
                                       const double* __restrict y0, double* __restrict mw, double* __restrict LM,
                                       double* __restrict Ly, double* __restrict G, double* __restrict g) {
  detail::columns_times(M, w, D, J, mw);
  for (int d = 0; d < D; ++d) Ly[d] = L[d] * y0[d];  // L = 0 where unobserved
  double info = 0.0;
  for (int j = 0; j < J; ++j) {
    const double* __restrict m = M + static_cast<std::ptrdiff_t>(j) * D;
    double* __restrict lm = LM + static_cast<std::ptrdiff_t>(j) * D;
    for (int d = 0; d < D; ++d) lm[d] = L[d] * m[d];
    info += detail::lanes_dot(lm, m, D);
    g[j] = lambda * g[j] + u * detail::lanes_dot(m, Ly, D);
    for (int k = 0; k <= j; ++k) {
      const double v = lambda * G[j + k * J] + u * detail::lanes_dot(m, LM + static_cast<std::ptrdiff_t>(k) * D, D);
      G[j + k * J] = v;
      G[k + j * J] = v;
    }
  }
  return info / J;
}

/// The offsets projected out of the style's system (see m_step), with A and c = C / N
/// from offset_sums and H the style's offset terms: solve -= A^T c + c^T A; s = S / N;
/// rhs = wysum - Lambda s; wsol -= H^T s + c^T rhs. (All D x J column-major, J x J solve.)
PHASECAST_HOT_KERNEL void eliminate_offsets(int D, int J, const double* __restrict A, const double* __restrict c,
                                            const double* __restrict H, const double* __restrict S,
                                            const double* __restrict inv_n, const double* __restrict wysum,
                                            const double* __restrict Lambda, double* __restrict s,
                                            double* __restrict rhs, double* __restrict solve, double* __restrict wsol) {
  for (int d = 0; d < D; ++d) {
    s[d] = S[d] * inv_n[d];
    rhs[d] = wysum[d] - Lambda[d] * s[d];
  }
  for (int j = 0; j < J; ++j) {
    const double* __restrict a_j = A + static_cast<std::ptrdiff_t>(j) * D;
    const double* __restrict c_j = c + static_cast<std::ptrdiff_t>(j) * D;
    for (int k = 0; k <= j; ++k) {
      const double* __restrict a_k = A + static_cast<std::ptrdiff_t>(k) * D;
      const double* __restrict c_k = c + static_cast<std::ptrdiff_t>(k) * D;
      const double v = detail::lanes_dot(a_j, c_k, D) + detail::lanes_dot(a_k, c_j, D);
      solve[j + k * J] -= v;
      if (k != j) solve[k + j * J] -= v;
    }
    wsol[j] -= detail::lanes_dot(H + static_cast<std::ptrdiff_t>(j) * D, s, D) + detail::lanes_dot(c_j, rhs, D);
  }
}

/// The offsets from their sums at the style w: b = (S - C w) / N (C D x J column-major).
PHASECAST_HOT_KERNEL void offsets_from_sums(int D, int J, const double* __restrict S, const double* __restrict C,
                                            const double* __restrict N, const double* __restrict w,
                                            double* __restrict b) {
  detail::columns_times(C, w, D, J, b);
  for (int d = 0; d < D; ++d) b[d] = (S[d] - b[d]) / N[d];
}

}  // namespace

void Estimator::m_step(const Eigen::Ref<const Eigen::VectorXd>& y, double u) {
  // On-line EM (eq. 14-16, 25-28, Sato & Ishii) as discounted sums: with
  // eta_t = (1 + lambda / eta_{t-1})^-1 the normalised statistics <<.>>_t are
  // S_t / sum_s lambda^(t-s) with S_t = lambda S_{t-1} + x_t, and the M-step solution
  // w = <<M^T M>>^-1 <<M^T y>> is the same for either; the sums make the priors
  // pseudo-frames that are forgotten like data. A frame that counts u frames (at the
  // model's rate) forgets lambda^u and adds u times its terms.
  const double lambda = std::abs(u - 1.0) < 1e-6 ? cfg_.forgetting : std::pow(cfg_.forgetting, u);
  table_->basis(ekf_.phase(), M_);  // M(x_t) at the posterior mean, D x J

  // Style: weighted normal equations, L = u robust / R (zero for unobserved channels).
  const double frame_info = style_sums(D_, J_, lambda, u, M_.data(), w_.data(), rinv_.data(), y0_.data(), mw_.data(),
                                       lm_.data(), e_.data(), G_.data(), g_.data());

  // Offsets, solved jointly with the style. Per channel, b_d = (S_d - C_d w) / N_d with
  // S <- lambda S + u y_d, C_d <- lambda C_d + u M_d, N <- lambda N + u, N starting at K
  // pseudo-frames of 0 (the ridge towards 0, ALGORITHM.md 5). Unweighted, so that a
  // channel far off can still be absorbed. Projected out of the style's weighted least
  // squares (below) they leave a J x J system; so every past frame's
  // offset evidence is read with the current style, not the style of its time. With
  // the offsets fitted frame by frame on y - M w_then, a new person's first frames, read
  // with the training's mean style, put the style's error into the offsets, and kept it
  // there for the offsets' memory (its low-motion channels: trunk lean, arm twist).
  solve_ = G_;
  wsol_ = g_;
  if (cfg_.offsets) {
    // Which channels go in this frame (keep: their decay, add: their count, and their
    // clamped y), then their sums (offset_sums: D x J, one row per channel).
    offset_inputs(D_, lambda, u, cfg_.snap_deg, cfg_.gate_level, seen_.data(), y0_.data(), mw_.data(), b_.data(),
                  z_.data(), snap_run_.data(), spike_run_.data(), b_keep_.data(), b_add_.data(), b_y_.data());
    b_sum_.array() = b_keep_.array() * b_sum_.array() + b_add_.array() * b_y_.array();
    b_count_.array() = b_keep_.array() * b_count_.array() + b_add_.array();
    b_inv_n_ = b_count_.cwiseInverse();
    elimination_weights(D_, lambda, u, b_keep_.data(), rinv_.data(), e_.data(), b_prior_.data(), b_wsum_.data(),
                        b_wysum_.data(), b_wcount_.data(), b_lambda_.data());
    offset_sums(D_, J_, lambda, u, b_keep_.data(), b_add_.data(), b_inv_n_.data(), M_.data(), lm_.data(),
                b_lambda_.data(), b_basis_.data(), b_weighted_.data(), b_scaled_.data(), b_cross_.data());
    for (int d = 0; d < D_; ++d) {
      if (snap_run_(d) < cfg_.snap_frames) continue;
      // Grossly off for snap_frames (08_10's rhand.rx sits at +176 deg, an equivalent
      // Euler solution of the training trials' -18): the whole difference at once,
      // b_d = y_d - M_d w, with the channel's sums of M and its count kept.
      b_sum_(d) = (y(d) - mw_(d)) * b_count_(d) + b_basis_.row(d).dot(w_);
      snap_run_(d) = 0.0;
      clear_cycle_memory(d);  // the channel jumped: what it did before is no guide
    }
    // Eliminate b by variable projection: with b_d(w) = s_d - c_d^T w (s = S / N, c_d = C_d / N),
    // minimise sum_t sum_d L_td (y_td - s_d - (M_td - c_d)^T w)^2 + K_d Lbar_d (s_d - c_d^T w)^2:
    // the prior's K_d pseudo-frames (y = 0, M = 0) weigh the channel's mean weight Lbar_d. Its
    // J x J matrix G - H^T c - c^T H + c^T Lambda c (H_d = sum L_d M_d, Lambda_d = sum L_d +
    // K_d Lbar_d) is a sum of squares: positive semi-definite whatever the weights do over
    // time. For weights constant in time it is G - H^T N^-1 C, b substituted into the style's
    // stationarity equations, which is what this used to solve; that system is not symmetric,
    // and under the robust weights and adapted R of a motion no style describes (49_06, the
    // cartwheel) it went indefinite: |w| ran away to 1e10 and the forecasts to 1e8 deg.
    // With A = H - Lambda c / 2 (offset_sums), the matrix is G - A^T c - c^T A.
    eliminate_offsets(D_, J_, b_cross_.data(), b_scaled_.data(), b_weighted_.data(), b_sum_.data(), b_inv_n_.data(),
                      b_wysum_.data(), b_lambda_.data(), b_y_.data(), b_rhs_.data(), solve_.data(), wsol_.data());
  }
  // A weak ridge towards the target style, in frames' worth of the current frame: it
  // keeps the first frames after a (re)start well posed without slowing adaptation.
  const auto& target = cfg_.style_prior_at_mean ? model_->mean_style : zero_style_;
  const double gamma = cfg_.style_prior_frames * frame_info;
  solve_.diagonal().array() += gamma;
  wsol_ += gamma * target;
  if (lu_solve(solve_, wsol_) && wsol_.allFinite()) w_ = wsol_;
  // The offsets and the mean pose at the new style (update_residual reads both).
  if (cfg_.offsets) offsets_from_sums(D_, J_, b_sum_.data(), b_basis_.data(), b_count_.data(), w_.data(), b_.data());
  style_mean(D_, J_, M_.data(), w_.data(), mw_.data());
}

float Estimator::carry(double lag) const {
  // beta at a lag in frames of the stream (tau / frame interval), linear between lags;
  // beta_0 = 1 (the residual itself), 0 beyond the lags learned.
  if (lag > resid_lags_ + 1e-6) return 0.0f;
  lag = std::min(lag, static_cast<double>(resid_lags_));
  const int i = static_cast<int>(lag);
  const double lo = i == 0 ? 1.0 : beta_(i - 1), hi = i < resid_lags_ ? beta_(i) : 0.0;
  return static_cast<float>(lo + (lag - i) * (hi - lo));
}

/// One forecast step in one pass over the channels: mu (the style mean M w on entry)
/// gets the offset b, the cycle memory's pull and the carried residual beta e;
/// sd = sqrt(noise + latent + dmu^2 P_phiphi), the noise r_keep r (what the carry leaves
/// of the forecast's own noise) but at least (1 - g) r_young (the model-only R, where the
/// memory's trust g in this phase is low). Then the move from the current pose `now`,
/// m = mu - now, is taken back by shrink (1 - g) sd^2 / (sd^2 + m^2) (shrink 0 where the
/// channel is not observed: EstimatorConfig::unseen_shrink).
PHASECAST_HOT_KERNEL void Estimator::forecast_step(int D, const float* __restrict b, const CycleCell& cell, float beta,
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

void Estimator::forecast(int steps, double dt_s, Forecast& out) const {
  if (!initialised_) throw Error("Estimator::forecast: no frame yet");
  if (steps < 1 || !(dt_s > 0.0)) throw Error("Estimator::forecast: need steps >= 1 and dt > 0");
  out.dt_s = dt_s;
  out.mean.resize(D_, steps);
  out.std.resize(D_, steps);
  b_f_ = b_.cast<float>();
  const bool own_noise = cfg_.forecast_r_s > 0.0;
  r_eff_f_ = r_eff_.cast<float>();
  const float* e = cfg_.residual_ar ? latest_residual() : nullptr;
  for (int d = 0; d < D_; ++d) resid_f_(d) = e ? e[d] : 0.0f;
  // The current pose: the latest frame that observed anything (hist_count_ >= 1 once
  // initialised); a channel it does not observe is not shrunk.
  const double* latest = hist_y_.col(hist_back(1)).data();
  const auto shrink = static_cast<float>(cfg_.unseen_shrink);
  for (int d = 0; d < D_; ++d) {
    const bool seen = std::isfinite(latest[d]);
    now_f_(d) = seen ? static_cast<float>(latest[d]) : 0.0f;
    shrink_f_(d) = seen ? shrink : 0.0f;
  }
  // x_{t+k|t} = A^k x_t (section 3.3) with its covariance, propagated in scalars (the
  // same recursion as PhaseEkf::predict); the std adds the phase uncertainty through
  // d mu / d phi, the GP variance and R (eq. 12).
  const float* held = cfg_.hold_fallback
                          ? held_frame_.col((held_next_ - 1 + held_frame_.cols()) % held_frame_.cols()).data()
                          : nullptr;  // the latest frame (arbitrate() stored it last)
  const Eigen::Matrix2d& P0 = ekf_.covariance();
  double p_ww = P0(0, 0), p_wp = P0(0, 1), p_pp = P0(1, 1);
  const double dphi = ekf_.omega() * dt_s;
  const double lag_per_step = dt_s / frame_dt_;  // the carry's lag, in the stream's frames
  if (dmu_steps_.cols() < steps) {  // grows once for a caller's horizon, then is reused
    dmu_steps_.resize(D_, steps);
    latent_steps_.resize(steps);
  }
  table_->mean_steps(ekf_.phase(), dphi, steps, w_, out.mean.data(), dmu_steps_.data(), latent_steps_.data());
  for (int k = 0; k < steps; ++k) {
    p_pp += dt_s * (2.0 * p_wp + dt_s * p_ww) + q_forecast_.q_phase * dt_s;
    p_wp += dt_s * p_ww;
    p_ww += q_forecast_.q_omega * dt_s;
    const double phi = ekf_.phase() + dphi * (k + 1);
    float* mean = out.mean.col(k).data();
    const auto latent = static_cast<float>(latent_steps_(k));
    const auto p_phi = static_cast<float>(p_pp);
    float* sd = out.std.col(k).data();
    const float beta = carry((k + 1) * lag_per_step);
    // The carry forecasts beta_k of the residual k steps on, so 1 - beta_k^2 of its
    // variance is left (beta_k is its lag-k correlation: the carry's regression).
    const float keep = own_noise && e ? 1.0f - beta * beta : 1.0f;
    forecast_step(D_, b_f_.data(), cycle_cell(phi), beta, resid_f_.data(),
                  own_noise ? r_forecast_.data() : r_eff_f_.data(), keep, r_eff_f_.data(), latent,
                  dmu_steps_.col(k).data(), p_phi, now_f_.data(), shrink_f_.data(), mean, sd);
    if (hold_weight_ > 0.0f && held) {  // towards the pose held now (observed channels)
      for (int d = 0; d < D_; ++d)
        if (std::isfinite(held[d])) mean[d] += hold_weight_ * (held[d] - mean[d]);
    }
  }
}

}  // namespace phasecast
