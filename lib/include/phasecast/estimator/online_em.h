/// @file
/// The on-line EM's M-step (paper eq. 13-16, 25-28, Sato & Ishii): the style w, solved
/// jointly with a per-channel offset b (beyond the paper: a person's posture), from
/// discounted sufficient statistics, y = M(phi) w + b.
///
/// With eta_t = (1 + lambda / eta_{t-1})^-1 the normalised statistics <<.>>_t are
/// S_t / sum_s lambda^(t-s) with S_t = lambda S_{t-1} + x_t, and the M-step solution
/// w = <<M^T L M>>^-1 <<M^T L y>> is the same for either; the discounted sums make the
/// priors pseudo-frames that are forgotten like data. A frame that counts u frames (at the
/// model's rate) forgets lambda^u and adds u times its terms.
#pragma once

#include <Eigen/Core>

namespace phasecast {

struct EmConfig {
  bool style_prior_at_mean = true;   ///< the style's ridge pulls towards the training mean (else towards 0)
  bool offsets = true;               ///< adapt the per-channel offset b
  double offset_prior_frames = 20.0; ///< the offsets' ridge towards 0: pseudo-frames of 0, forgotten like data
  int snap_frames = 3;               ///< frames a channel is off by more than kSnapDeg before its offset snaps
};

class OnlineEm {
 public:
  static constexpr double kStylePriorFrames = 0.01;  ///< the style's ridge, in frames' worth of the current frame:
                                                     ///< keeps a (re)start well posed without slowing adaptation
  static constexpr double kSnapDeg = 90.0;  ///< a channel this far off (an equivalent Euler solution) snaps its offset

  /// forgetting: lambda per frame at the model's rate, in (0, 1]; gate_level: the frame
  /// gate (|z|), beyond which a lone value waits a frame before it enters its offset;
  /// mean_style (J): the training's, the style's start and ridge target.
  OnlineEm(int channels, const EmConfig& config, double forgetting, double gate_level,
           const Eigen::VectorXd& mean_style);

  /// Forget everything: the training's mean style, no offsets.
  void reset();
  /// Restart the statistics at the training's mean style; the offsets carry over as their
  /// prior's mean (a person's calibration).
  void restart();
  /// A new person: the offsets back to 0 and the statistics restarted.
  void forget_person();

  /// The M-step on frame y (D, degrees; NaN unobserved) that counts u frames, with the
  /// basis M (D x J) at the posterior phase and the frame's linearisation: L (D, the robust
  /// weight over R, 1/deg^2; 0 unobserved), seen / y0 (its 0 / 1 mask and its values with 0
  /// where unobserved) and z (its normalised residuals). Returns how many channels' offsets
  /// snapped (snapped() names them).
  int step(const Eigen::Ref<const Eigen::VectorXd>& y, double u, const Eigen::MatrixXd& M, const double* L,
            const double* seen, const double* y0, const double* z);

  const Eigen::VectorXd& style() const { return w_; }   ///< J
  const Eigen::VectorXd& offset() const { return b_; }  ///< D, degrees
  /// M w at the style after the last step (D, degrees).
  const Eigen::VectorXd& style_pose() const { return mw_; }
  /// Whether channel d's offset snapped in the last step (what it did before is no guide).
  bool snapped(int d) const { return snapped_(d) > 0.0; }

 private:
  /// The offsets' part of step(): their sums, their snaps, and their elimination from the
  /// style's system (solve_, wsol_), at the frame's discount lambda.
  void offsets_step(const Eigen::Ref<const Eigen::VectorXd>& y, double u, double lambda, const Eigen::MatrixXd& M,
                    const double* L, const double* seen, const double* y0, const double* z);

  EmConfig cfg_;
  double forgetting_, gate_level_;
  Eigen::VectorXd mean_style_, zero_style_;
  Eigen::VectorXd w_, b_;     // J; D
  Eigen::MatrixXd G_;         // J x J: sum lambda^(t-s) M^T L M
  Eigen::VectorXd g_;         // J:     sum lambda^(t-s) M^T L (y - b)
  Eigen::VectorXd b_sum_;     // D: forgetting sum of u y_d (plus the prior's zeros)
  Eigen::VectorXd b_count_;   // D: forgetting count of frames (plus the prior's pseudo-frames)
  Eigen::MatrixXd b_basis_;     // D x J: row d the forgetting sum of u M_d
  Eigen::MatrixXd b_weighted_;  // D x J: row d the forgetting sum of u L_d M_d (the style's weights)
  Eigen::VectorXd b_wsum_;      // D: forgetting sum of u L_d (the style's weight of channel d)
  Eigen::VectorXd b_wysum_;     // D: forgetting sum of u L_d y_d
  Eigen::VectorXd b_wcount_;    // D: forgetting count of the frames in those sums
  Eigen::VectorXd b_prior_;     // D: the prior's pseudo-frames left in b_count_ (forgotten with it)
  Eigen::VectorXd snap_run_;    // D: consecutive frames a channel was off by more than kSnapDeg
  Eigen::VectorXd spike_run_;   // D: consecutive frames a channel's |z| exceeded the gate
  Eigen::VectorXd snapped_;     // D: 1 where the last step snapped the offset
  int snaps_ = 0;               // how many it snapped (the mask is cleared only after some)
  // Work space (no per-frame allocation).
  Eigen::MatrixXd b_scaled_;    // D x J: C / N, row d the channel's mean of M
  Eigen::MatrixXd b_cross_;     // D x J: A = H - Lambda c / 2
  Eigen::MatrixXd lm_;          // D x J: L M
  Eigen::VectorXd b_lambda_, b_rhs_, b_keep_, b_add_, b_y_, b_inv_n_;  // D
  Eigen::VectorXd mw_, e_;      // D: M w; L y
  Eigen::MatrixXd solve_;       // J x J (not symmetric)
  Eigen::VectorXd wsol_;        // J
};

}  // namespace phasecast
