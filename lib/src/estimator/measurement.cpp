// Measurement: the frame against the model at the predicted state. Innovations,
// normalised residuals, robust weights and the frame's precision for the filter and the
// M-step (section 3.2; the robust weights and the adapted R are beyond the paper).
#include "phasecast/estimator/measurement.h"

#include <algorithm>
#include <cmath>

#include "../kernel.h"

namespace phasecast {

namespace {

constexpr double kMedianAbsNormal = 0.6744897501960817;  // median of |z|, z ~ N(0, 1)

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

/// The frame's residuals r = y - mu and normalised residuals z = r / sqrt(R + dmu^2 P_phiphi)
/// (both 0 for a channel not observed) over the D channels, branch-free so that the square
/// roots and divisions run at the kernels' width.
PHASECAST_HOT_KERNEL void residuals(int D, double p_phi, const double* __restrict seen, const double* __restrict y0,
                                    const double* __restrict mu, const double* __restrict dmu,
                                    const double* __restrict r_eff, double* __restrict r, double* __restrict z) {
  for (int d = 0; d < D; ++d) {
    const double rv = (y0[d] - mu[d]) * seen[d];
    r[d] = rv;
    z[d] = rv / std::sqrt(r_eff[d] + dmu[d] * dmu[d] * p_phi);
  }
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

Measurement::Measurement(const MeasurementConfig& config, Eigen::VectorXd r_floor_deg2)
    : cfg_(config), r_floor_deg2_(std::move(r_floor_deg2)), r_deg2_(r_floor_deg2_) {
  const auto D = r_floor_deg2_.size();
  for (Eigen::VectorXd* v : {&mu_, &dmu_, &r_, &z_, &weight_, &rinv_, &filter_rinv_, &seen_, &y0_, &sorted_})
    v->resize(D);
}

FrameLevel Measurement::linearise(const Eigen::Ref<const Eigen::VectorXd>& y, const BasisTable& table,
                                  double phase_rad, double p_phiphi_rad2, const Eigen::VectorXd& style,
                                  const Eigen::VectorXd& offset_deg, double info) {
  const int D = static_cast<int>(y.size());
  observed(D, y.data(), seen_.data(), y0_.data());  // the M-step reads them too
  table.mean(phase_rad, style, mu_, dmu_);
  mu_ += offset_deg;
  residuals(D, p_phiphi_rad2, seen_.data(), y0_.data(), mu_.data(), dmu_.data(), r_deg2_.data(), r_.data(),
            z_.data());
  int n = 0;
  for (int d = 0; d < D; ++d)
    if (std::isfinite(y(d))) sorted_(n++) = std::abs(z_(d));
  std::nth_element(sorted_.data(), sorted_.data() + n / 2, sorted_.data() + n);
  FrameLevel level;
  level.median_abs_z = sorted_(n / 2);
  // The Cauchy scale is in standard deviations of the frame's own spread when that is
  // wider than R says (median |z| / 0.6745, the MAD's: 1 for N(0, 1)): a channel is
  // an outlier among the others, not merely far from a state still far off. Against R
  // alone, a track that starts off (a new person, the phase 0.4 rad out) down-weighted
  // exactly the channels that showed it and locked onto the wrong speed for seconds.
  const double scale = cfg_.robust_scale_sd * std::max(1.0, level.median_abs_z / kMedianAbsNormal);
  const double inv_c2 = cfg_.robust_scale_sd > 0.0 ? 1.0 / (scale * scale) : 0.0;
  robust_precision(D, inv_c2, seen_.data(), z_.data(), r_deg2_.data(), weight_.data(), rinv_.data());
  info_ = info;
  if (info < 1.0) filter_rinv_.noalias() = info * rinv_;
  // The change statistic: a higher quantile, which sees a change confined to a subset
  // of the channels (walk -> run moves mostly the legs) yet ignores a few bad ones.
  const int q = std::clamp(static_cast<int>(cfg_.change_quantile * n), n / 2, n - 1);
  std::nth_element(sorted_.data() + n / 2, sorted_.data() + q, sorted_.data() + n);
  level.change_abs_z = sorted_(q);
  return level;
}

void Measurement::adapt_noise(const Eigen::Ref<const Eigen::VectorXd>& y, double dt_s) {
  if (!(cfg_.r_adapt_s > 0.0 && dt_s > 0.0)) return;
  // On-line R (calibration): the training R is too small for new people; follow the
  // squared innovations, floored at the training R.
  const double a = std::min(1.0, dt_s / cfg_.r_adapt_s);
  const auto target = r_.array().square().min(kMaxSquaredMissRatio * r_deg2_.array());  // one wild frame moves it little
  r_deg2_ = y.array().isFinite().select(r_floor_deg2_.array().max(r_deg2_.array() + a * (target - r_deg2_.array())),
                                        r_deg2_.array());
}

}  // namespace phasecast
