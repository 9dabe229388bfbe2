/// @file
/// Bilinear style/state factorisation of aligned mean cycles (paper eq. 6-10).
///
/// S training styles (trials), each a mean cycle Y_s of C phases x D channels
/// (degrees), are written as Y_s ~ sum_j w_sj Ybar_j with J style components:
/// the style matrix W is S x J and each basis Ybar_j is C x D.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "phasecast/gp.h"

namespace phasecast {

struct BilinearFactors {
  Eigen::MatrixXd styles;               ///< W, S x J (row s = style of trial s)
  std::vector<Eigen::MatrixXd> bases;   ///< Ybar_j, J of them, each C x D
  Eigen::VectorXd singular_values;      ///< full spectrum of the S x CD data matrix

  int style_count() const { return static_cast<int>(styles.cols()); }
  /// sum_j w_sj Ybar_j for training style s (C x D).
  Eigen::MatrixXd reconstruct(int s) const;
  /// Scale every basis to unit Frobenius norm and the styles inversely (removes the
  /// scale ambiguity w_sj Ybar_j, docs/algorithm.md, section 4).
  void normalise();
};

/// Tenenbaum-Freeman SVD (eq. 6): rows vec(Y_s) of an S x CD matrix; W = (U S)[:, :J],
/// Ybar_j = row j of V^T reshaped C x D. No mean is removed. Requires 1 <= J <= S.
BilinearFactors factorise_svd(const std::vector<Eigen::MatrixXd>& cycles, int styles);

/// The negative log posterior of eq. 8 (to be minimised; the paper's "minimise the
/// posterior" means maximise it), with its analytic gradient:
///   1/(2 sigma^2) sum_s |Y_s - sum_j w_sj Ybar_j|^2                 (Gaussian residual)
/// + sum_j [D/2 log|K_j| + 1/2 tr(K_j^-1 Xout_j Xout_j^T)]          (GPDM prior, eq. 7, 9)
/// + gamma/2 |W|^2                                                   (style prior)
/// where Xin_j = Ybar_j (rows c = 1..C), Xout_j = the rows shifted by one phase with
/// the chain wrapping (row C is followed by row 1), and K_j the eq. 7 kernel over Xin_j.
/// The variable vector packs W (column-major) then each Ybar_j (column-major).
class MapObjective {
 public:
  /// Fixes sigma^2, gamma and each basis's kernel parameters alpha from `init`
  /// (scaled to the data; see the .cpp for the rules).
  MapObjective(const std::vector<Eigen::MatrixXd>& cycles, const BilinearFactors& init);
  /// Explicit parameters, for tests.
  MapObjective(const std::vector<Eigen::MatrixXd>& cycles, int styles, double noise_variance,
               double style_precision, std::vector<GpHyper> alpha);

  double operator()(const Eigen::VectorXd& x, Eigen::VectorXd& grad) const;
  Eigen::VectorXd pack(const BilinearFactors& f) const;
  void unpack(const Eigen::VectorXd& x, BilinearFactors& f) const;

  double noise_variance() const { return sigma2_; }
  double style_precision() const { return gamma_; }
  const std::vector<GpHyper>& alpha() const { return alpha_; }

 private:
  Eigen::MatrixXd Y_;  // S x CD, row s = Y_s flattened phase-major (c * D + d)
  Eigen::Index S_, C_, D_, J_;
  double sigma2_, gamma_;
  std::vector<GpHyper> alpha_;
};

struct MapReport {
  double objective_before = 0.0;  ///< negative log posterior at the SVD solution
  double objective_after = 0.0;
  int iterations = 0;
  double noise_variance = 0.0;    ///< sigma^2 of the residual term, degrees^2
};

/// Refine `factors` by L-BFGS on MapObjective (eq. 8-10), then normalise the bases.
MapReport refine_map(BilinearFactors& factors, const std::vector<Eigen::MatrixXd>& cycles,
                     int max_iterations = 300);

}  // namespace phasecast
