/// @file
/// Fast evaluation of a model's style bases mu_j(phi) for the per-frame hot path.
///
/// The GP means of eq. 11 are smooth periodic functions of phase; evaluating them
/// exactly costs a kernel against every training phase (C) for every call. Here they
/// are tabulated once on G equally spaced phases and interpolated linearly; the phase
/// derivative is the slope of the interpolant. With the default G = 1024 the values
/// stay within 0.001 degrees of the exact GP mean on the CMU models (tests check
/// 0.01). Values are stored in single precision (1e-5 degrees is far below anything
/// measured; it halves the memory traffic and doubles the SIMD width of the forecast
/// loop). The GP variance s_j(phi) is tabulated too. Read-only after construction:
/// share one table between any number of estimators and threads.
#pragma once

#include <Eigen/Core>

#include "phasecast/model.h"

namespace phasecast {

class BasisTable {
 public:
  explicit BasisTable(const Model& model, int nodes = 1024);

  int channels() const { return static_cast<int>(values_.rows()); }
  int styles() const { return styles_; }
  int nodes() const { return nodes_; }

  /// M(phi), D x J (column j = mu_j(phi), degrees).
  void basis(double phi, Eigen::Ref<Eigen::MatrixXd> M) const;

  /// mean = M(phi) w (D, degrees) and dmean = dM/dphi w (D, degrees/rad), without
  /// forming M, into arrays of D values (T = double or float); `latent`, if given,
  /// receives latent_variance(phi, w).
  template <typename T>
  void mean(double phi, const Eigen::Ref<const Eigen::VectorXd>& style, T* mean, T* dmean_dphi,
            double* latent = nullptr) const;
  void mean(double phi, const Eigen::Ref<const Eigen::VectorXd>& style, Eigen::Ref<Eigen::VectorXd> mean,
            Eigen::Ref<Eigen::VectorXd> dmean_dphi) const {
    this->mean<double>(phi, style, mean.data(), dmean_dphi.data());
  }

  /// A forecast's steps in one call: mean(phi_k, style) and its phase derivative for
  /// phi_k = phi0 + dphi k, k = 1..steps, into column k - 1 of D x steps column-major
  /// arrays (degrees, degrees/rad), and latent[k - 1] = latent_variance(phi_k, style).
  /// The same values as `steps` calls of mean<float> (the latent variance to rounding),
  /// without their per-call overhead.
  void mean_steps(double phi0, double dphi, int steps, const Eigen::Ref<const Eigen::VectorXd>& style, float* mean,
                  float* dmean_dphi, double* latent) const;

  /// sum_j w_j^2 s_j(phi): the latent GP variance of eq. 12 (degrees^2, same for every channel).
  double latent_variance(double phi, const Eigen::Ref<const Eigen::VectorXd>& style) const;

 private:
  struct Cell {
    Eigen::Index left, right;  // column offsets of the two nodes' D x J blocks
    double t;                  // position in the cell, [0, 1)
  };
  Cell locate(double phi) const;
  double latent_at(const Cell& c, const Eigen::Ref<const Eigen::VectorXd>& style) const;

  int nodes_ = 0;
  int styles_ = 0;
  double step_ = 0.0;         // rad between nodes
  Eigen::MatrixXf values_;    // D x (G J): node g's block mu_j(phi_g) at columns [g J, g J + J)
  Eigen::MatrixXd variance_;  // J x G: s_j(phi_g)
};

}  // namespace phasecast
