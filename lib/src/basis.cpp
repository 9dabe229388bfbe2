#include "phasecast/basis.h"

#include <cmath>
#include <numbers>

#include "phasecast/error.h"
#include "phasecast/filter.h"

namespace phasecast {

BasisTable::BasisTable(const Model& model, int nodes)
    : nodes_(nodes), styles_(model.style_count()), step_(2.0 * std::numbers::pi / nodes) {
  if (nodes < 8) throw Error("BasisTable: need at least 8 nodes, got " + std::to_string(nodes));
  const int D = model.channel_count(), J = styles_;
  values_.resize(D, static_cast<Eigen::Index>(nodes) * J);
  slopes_.resize(D, static_cast<Eigen::Index>(nodes) * J);
  variance_.resize(J, nodes);
  for (int g = 0; g < nodes; ++g) {
    const double phi = g * step_;
    for (int j = 0; j < J; ++j) {
      const PhaseGp& gp = model.bases[static_cast<size_t>(j)];
      values_.col(static_cast<Eigen::Index>(g) * J + j) = gp.mean(phi);
      slopes_.col(static_cast<Eigen::Index>(g) * J + j) = gp.dmean_dphi(phi);
      variance_(j, g) = gp.variance(phi);
    }
  }
}

BasisTable::Cell BasisTable::locate(double phi) const {
  const double u = wrap_phase(phi) / step_;
  auto g = static_cast<Eigen::Index>(u);
  if (g >= nodes_) g = nodes_ - 1;  // phi rounding to 2 pi
  const Eigen::Index next = g + 1 == nodes_ ? 0 : g + 1;
  return {g * styles_, next * styles_, u - static_cast<double>(g)};
}

namespace {
// Cubic Hermite weights on a cell of width h at position t: value and d/dphi.
struct Hermite {
  double v0, d0, v1, d1;      // f  = v0 f0 + d0 f0' + v1 f1 + d1 f1'
  double dv0, dd0, dv1, dd1;  // f' = dv0 f0 + dd0 f0' + dv1 f1 + dd1 f1'
  Hermite(double t, double h) {
    const double t2 = t * t, t3 = t2 * t;
    v0 = 2 * t3 - 3 * t2 + 1;
    d0 = (t3 - 2 * t2 + t) * h;
    v1 = -2 * t3 + 3 * t2;
    d1 = (t3 - t2) * h;
    dv0 = (6 * t2 - 6 * t) / h;
    dd0 = 3 * t2 - 4 * t + 1;
    dv1 = -dv0;
    dd1 = 3 * t2 - 2 * t;
  }
};
}  // namespace

void BasisTable::basis(double phi, Eigen::Ref<Eigen::MatrixXd> M, Eigen::MatrixXd* dM) const {
  const Cell c = locate(phi);
  const Hermite w(c.t, step_);
  const auto V0 = values_.middleCols(c.left, styles_), V1 = values_.middleCols(c.right, styles_);
  const auto S0 = slopes_.middleCols(c.left, styles_), S1 = slopes_.middleCols(c.right, styles_);
  M = w.v0 * V0 + w.d0 * S0 + w.v1 * V1 + w.d1 * S1;
  if (dM) *dM = w.dv0 * V0 + w.dd0 * S0 + w.dv1 * V1 + w.dd1 * S1;
}

void BasisTable::mean(double phi, const Eigen::Ref<const Eigen::VectorXd>& style, Eigen::Ref<Eigen::VectorXd> mean,
                      Eigen::Ref<Eigen::VectorXd> dmean) const {
  const Cell c = locate(phi);
  const Hermite w(c.t, step_);
  // Contract each node block with the style first (gemv with a scale: no temporaries).
  const auto V0 = values_.middleCols(c.left, styles_), V1 = values_.middleCols(c.right, styles_);
  const auto S0 = slopes_.middleCols(c.left, styles_), S1 = slopes_.middleCols(c.right, styles_);
  mean.noalias() = w.v0 * (V0 * style);
  mean.noalias() += w.d0 * (S0 * style);
  mean.noalias() += w.v1 * (V1 * style);
  mean.noalias() += w.d1 * (S1 * style);
  dmean.noalias() = w.dv0 * (V0 * style);
  dmean.noalias() += w.dd0 * (S0 * style);
  dmean.noalias() += w.dv1 * (V1 * style);
  dmean.noalias() += w.dd1 * (S1 * style);
}

double BasisTable::latent_variance(double phi, const Eigen::Ref<const Eigen::VectorXd>& style) const {
  const Cell c = locate(phi);
  const Eigen::Index g0 = c.left / styles_, g1 = c.right / styles_;
  double v = 0.0;
  for (int j = 0; j < styles_; ++j)
    v += style(j) * style(j) * ((1.0 - c.t) * variance_(j, g0) + c.t * variance_(j, g1));
  return v;
}

}  // namespace phasecast
