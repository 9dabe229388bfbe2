// The on-line EM's M-step (section 3.2, eq. 13-16 and 25-28): the style, solved jointly
// with a per-channel offset (beyond the paper: a person's posture), from discounted
// sufficient statistics.
#include <algorithm>
#include <cmath>

#include "../kernel.h"
#include "internal.h"
#include "phasecast/estimator.h"
#include "phasecast/estimator/online_em.h"

namespace phasecast {

namespace {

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

/// The style's mean pose mw = M w over the D channels (M D x J column-major).
PHASECAST_HOT_KERNEL void style_mean(int D, int J, const double* __restrict M, const double* __restrict w,
                                     double* __restrict mw) {
  detail::columns_times(M, w, D, J, mw);
}

OnlineEm::OnlineEm(int channels, const EmConfig& config, double forgetting, double gate_level,
                   const Eigen::VectorXd& mean_style)
    : cfg_(config),
      forgetting_(forgetting),
      gate_level_(gate_level),
      mean_style_(mean_style),
      zero_style_(Eigen::VectorXd::Zero(mean_style.size())) {
  const auto D = static_cast<Eigen::Index>(channels), J = mean_style.size();
  for (Eigen::VectorXd* v : {&b_, &b_sum_, &b_count_, &b_wsum_, &b_wysum_, &b_wcount_, &b_prior_, &snap_run_,
                             &spike_run_, &snapped_, &b_lambda_, &b_rhs_, &b_keep_, &b_add_, &b_y_, &b_inv_n_, &mw_, &e_})
    v->resize(D);
  for (Eigen::MatrixXd* m : {&b_basis_, &b_weighted_, &b_scaled_, &b_cross_, &lm_}) m->resize(D, J);
  G_.resize(J, J);
  solve_.resize(J, J);
  g_.resize(J);
  wsol_.resize(J);
  reset();
}

void OnlineEm::reset() {
  b_.setZero();
  snap_run_.setZero();
  spike_run_.setZero();
  snapped_.setZero();
  snaps_ = 0;
  restart();
}

void OnlineEm::restart() {
  G_.setZero();
  g_.setZero();
  b_count_.setConstant(cfg_.offset_prior_frames);
  b_sum_ = b_.cwiseProduct(b_count_);  // the offsets carry over (a person's calibration)
  b_basis_.setZero();
  b_weighted_.setZero();
  b_wsum_.setZero();
  b_wcount_.setZero();
  b_wysum_.setZero();
  b_prior_.setConstant(cfg_.offset_prior_frames);
  w_ = mean_style_;
}

void OnlineEm::forget_person() {
  b_.setZero();
  restart();
}

// Inlined into step(), its only caller: out of line, the split cost 45 instructions a frame
// (registers saved and the sizes read again) of the 54.5k.
[[gnu::always_inline]] inline void OnlineEm::offsets_step(const Eigen::Ref<const Eigen::VectorXd>& y, double u, double lambda,
                            const Eigen::MatrixXd& M, const double* L, const double* seen, const double* y0,
                            const double* z) {
  const auto D = static_cast<int>(b_.size()), J = static_cast<int>(w_.size());
  // Which channels go in this frame (keep: their decay, add: their count, and their
  // clamped y), then their sums (offset_sums: D x J, one row per channel).
  offset_inputs(D, lambda, u, kSnapDeg, gate_level_, seen, y0, mw_.data(), b_.data(), z, snap_run_.data(),
                spike_run_.data(), b_keep_.data(), b_add_.data(), b_y_.data());
  b_sum_.array() = b_keep_.array() * b_sum_.array() + b_add_.array() * b_y_.array();
  b_count_.array() = b_keep_.array() * b_count_.array() + b_add_.array();
  b_inv_n_ = b_count_.cwiseInverse();
  elimination_weights(D, lambda, u, b_keep_.data(), L, e_.data(), b_prior_.data(), b_wsum_.data(), b_wysum_.data(),
                      b_wcount_.data(), b_lambda_.data());
  offset_sums(D, J, lambda, u, b_keep_.data(), b_add_.data(), b_inv_n_.data(), M.data(), lm_.data(),
              b_lambda_.data(), b_basis_.data(), b_weighted_.data(), b_scaled_.data(), b_cross_.data());
  for (int d = 0; d < D; ++d) {
    if (snap_run_(d) < cfg_.snap_frames) continue;
    // Grossly off for snap_frames (08_10's rhand.rx sits at +176 deg, an equivalent
    // Euler solution of the training trials' -18): the whole difference at once,
    // b_d = y_d - M_d w, with the channel's sums of M and its count kept.
    b_sum_(d) = (y(d) - mw_(d)) * b_count_(d) + b_basis_.row(d).dot(w_);
    snap_run_(d) = 0.0;
    snapped_(d) = 1.0;
    ++snaps_;
  }
  // Eliminate b by variable projection: with b_d(w) = s_d - c_d^T w (s = S / N, c_d = C_d / N),
  // minimise sum_t sum_d L_td (y_td - s_d - (M_td - c_d)^T w)^2 + K_d Lbar_d (s_d - c_d^T w)^2:
  // the prior's K_d pseudo-frames (y = 0, M = 0) weigh the channel's mean weight Lbar_d. Its
  // J x J matrix G - H^T c - c^T H + c^T Lambda c (H_d = sum L_d M_d, Lambda_d = sum L_d +
  // K_d Lbar_d) is a sum of squares: positive semi-definite whatever the weights do over
  // time. For weights constant in time it is G - H^T N^-1 C, b substituted into the style's
  // stationarity equations; that system is not symmetric, and under the robust weights and
  // adapted R of a motion no style describes (49_06, the cartwheel) it went indefinite: |w|
  // ran away to 1e10 and the forecasts to 1e8 deg. With A = H - Lambda c / 2
  // (offset_sums), the matrix is G - A^T c - c^T A.
  eliminate_offsets(D, J, b_cross_.data(), b_scaled_.data(), b_weighted_.data(), b_sum_.data(), b_inv_n_.data(),
                    b_wysum_.data(), b_lambda_.data(), b_y_.data(), b_rhs_.data(), solve_.data(), wsol_.data());
}

int OnlineEm::step(const Eigen::Ref<const Eigen::VectorXd>& y, double u, const Eigen::MatrixXd& M, const double* L,
                    const double* seen, const double* y0, const double* z) {
  const auto D = static_cast<int>(b_.size()), J = static_cast<int>(w_.size());
  const double lambda = std::abs(u - 1.0) < 1e-6 ? forgetting_ : std::pow(forgetting_, u);

  // Style: weighted normal equations, L = u robust / R (zero for unobserved channels).
  const double frame_info =
      style_sums(D, J, lambda, u, M.data(), w_.data(), L, y0, mw_.data(), lm_.data(), e_.data(), G_.data(), g_.data());

  // Offsets, solved jointly with the style. Per channel, b_d = (S_d - C_d w) / N_d with
  // S <- lambda S + u y_d, C_d <- lambda C_d + u M_d, N <- lambda N + u, N starting at K
  // pseudo-frames of 0 (the ridge towards 0). Unweighted, so that a channel far off can
  // still be absorbed. Projected out of the style's weighted least squares (below) they
  // leave a J x J system; so every past frame's offset evidence is read with the current
  // style, not the style of its time. With the offsets fitted frame by frame on
  // y - M w_then, a new person's first frames, read with the training's mean style, put
  // the style's error into the offsets, and kept it there for the offsets' memory (its
  // low-motion channels: trunk lean, arm twist).
  solve_ = G_;
  wsol_ = g_;
  if (snaps_ > 0) snapped_.setZero();
  snaps_ = 0;
  if (cfg_.offsets) offsets_step(y, u, lambda, M, L, seen, y0, z);
  // A weak ridge towards the target style, in frames' worth of the current frame.
  const auto& target = cfg_.style_prior_at_mean ? mean_style_ : zero_style_;
  const double gamma = kStylePriorFrames * frame_info;
  solve_.diagonal().array() += gamma;
  wsol_ += gamma * target;
  if (lu_solve(solve_, wsol_) && wsol_.allFinite()) w_ = wsol_;
  // The offsets and the mean pose at the new style.
  if (cfg_.offsets) offsets_from_sums(D, J, b_sum_.data(), b_basis_.data(), b_count_.data(), w_.data(), b_.data());
  style_mean(D, J, M.data(), w_.data(), mw_.data());
  return snaps_;
}

void Estimator::m_step(const Eigen::Ref<const Eigen::VectorXd>& y, double u) {
  table_->basis(ekf_.phase(), M_);  // M(x_t) at the posterior mean, D x J
  const Measurement& m = measurement_;
  if (em_.step(y, u, M_, m.precision().data(), m.seen(), m.observed_deg(), m.normalised().data()) == 0) return;
  for (int d = 0; d < D_; ++d)
    if (em_.snapped(d)) memory_.clear(d);  // the channel jumped: what it did before is no guide
}

void Estimator::forget_the_person() {
  // It may be a new person: offsets and noise differ.
  em_.forget_person();
  measurement_.reset();
  forecast_noise_.restart(measurement_.floor_deg2());
}

}  // namespace phasecast
