/// @file
/// Fast evaluation of a model's style bases mu_j(phi) for the per-frame hot path.
///
/// The GP means of eq. 11 are smooth periodic functions of phase; evaluating them
/// exactly costs a kernel against every training phase (C) for every call. Here they
/// are tabulated once, with their phase derivatives, on G equally spaced nodes and
/// evaluated by cubic Hermite interpolation (error O(h^4); under 1e-4 degrees for the
/// shipped model with G = 256, see tests). The GP variance s_j(phi) is tabulated too
/// and interpolated linearly. Read-only after construction: share one table between
/// any number of estimators and threads.
#pragma once

#include <Eigen/Core>

#include "phasecast/model.h"

namespace phasecast {

class BasisTable {
 public:
  explicit BasisTable(const Model& model, int nodes = 256);

  int channels() const { return static_cast<int>(values_.rows()); }
  int styles() const { return styles_; }
  int nodes() const { return nodes_; }

  /// M(phi), D x J (column j = mu_j(phi), degrees), and dM/dphi (degrees/rad) if non-null.
  void basis(double phi, Eigen::Ref<Eigen::MatrixXd> M, Eigen::MatrixXd* dM_dphi = nullptr) const;

  /// mean = M(phi) w (D, degrees) and dmean = dM/dphi w (D, degrees/rad), without forming M.
  void mean(double phi, const Eigen::Ref<const Eigen::VectorXd>& style, Eigen::Ref<Eigen::VectorXd> mean,
            Eigen::Ref<Eigen::VectorXd> dmean_dphi) const;

  /// sum_j w_j^2 s_j(phi): the latent GP variance of eq. 12 (degrees^2, same for every channel).
  double latent_variance(double phi, const Eigen::Ref<const Eigen::VectorXd>& style) const;

 private:
  struct Cell {
    Eigen::Index left, right;  // column offsets of the two nodes' D x J blocks
    double t;                  // position in the cell, [0, 1)
  };
  Cell locate(double phi) const;

  int nodes_ = 0;
  int styles_ = 0;
  double step_ = 0.0;        // rad between nodes
  Eigen::MatrixXd values_;   // D x (G J): node g's block mu_j(phi_g) at columns [g J, g J + J)
  Eigen::MatrixXd slopes_;   // D x (G J): d mu_j / d phi at the nodes
  Eigen::MatrixXd variance_; // J x G: s_j(phi_g)
};

}  // namespace phasecast
