/// @file
/// Gaussian-process regression over the phase circle (paper eq. 11).
///
/// Inputs are phases phi (radians) embedded as g(phi) = [cos phi, sin phi]; the
/// kernel is k(x, x') = b1 exp(-b2/2 |x - x'|^2) + b3 x.x' + b4^-1 delta, i.e. in
/// terms of the phase difference d: |x - x'|^2 = 2 - 2 cos d and x.x' = cos d.
/// Training phases are the C grid phases phi_c = 2 pi c / C; the D outputs share
/// the kernel (one GP per style basis, C x D targets).
#pragma once

#include <Eigen/Core>

namespace phasecast {

/// Kernel hyperparameters (eq. 11's b1..b4). Variances in the units of the targets squared.
struct GpHyper {
  double signal_variance = 1.0;   ///< b1
  double inv_length_sq = 1.0;     ///< b2, 1 / (length scale in embedding units)^2
  double linear_variance = 0.0;   ///< b3
  double noise_precision = 1e6;   ///< b4 (noise variance is 1 / b4)
};

/// Log marginal likelihood log p(Y | phases, hyper) of C x D targets on the uniform
/// phase grid, with the gradient with respect to (log b1, log b2, log b3, log b4)
/// when `dlog` is non-null (Rasmussen & Williams eq. 5.9).
double gp_log_marginal_likelihood(const Eigen::MatrixXd& targets, const GpHyper& hyper,
                                  Eigen::Vector4d* dlog = nullptr);

/// Maximise the marginal likelihood over the hyperparameters (L-BFGS-B on their
/// logarithms, bounded relative to the targets' second moment so that noise-free
/// mean cycles cannot drive the noise to zero). Deterministic.
GpHyper fit_gp_hyper(const Eigen::MatrixXd& targets);

/// A GP fitted to C x D targets on the uniform phase grid, ready to predict.
class PhaseGp {
 public:
  PhaseGp() = default;
  /// Condition on targets (C x D) with the given hyperparameters.
  PhaseGp(const GpHyper& hyper, const Eigen::MatrixXd& targets);
  /// Rebuild from stored weights (the model file): `weights` is C x D = K^-1 Y. K^-1
  /// depends only on the hyperparameters and C, so it is recomputed, not stored.
  static PhaseGp from_weights(const GpHyper& hyper, Eigen::MatrixXd weights);

  int phases() const { return static_cast<int>(weights_.rows()); }
  int channels() const { return static_cast<int>(weights_.cols()); }
  const GpHyper& hyper() const { return hyper_; }
  const Eigen::MatrixXd& weights() const { return weights_; }     ///< C x D, K^-1 Y
  const Eigen::MatrixXd& k_inverse() const { return k_inverse_; }  ///< C x C

  /// Kernel between phase phi (rad) and every training phase, without the noise term (C).
  Eigen::VectorXd kernel_vector(double phi) const;
  /// Predictive mean mu(g(phi)) = Y^T K^-1 k(phi), D channels.
  Eigen::VectorXd mean(double phi) const;
  /// d mu / d phi, D channels (per radian).
  Eigen::VectorXd dmean_dphi(double phi) const;
  /// Predictive variance of the latent function, k(x,x) - k^T K^-1 k (noise excluded).
  double variance(double phi) const;

 private:
  GpHyper hyper_;
  Eigen::MatrixXd weights_;
  Eigen::MatrixXd k_inverse_;
};

/// Kernel value between two phases (rad) without the noise term.
double phase_kernel(const GpHyper& hyper, double phi_a, double phi_b);

}  // namespace phasecast
