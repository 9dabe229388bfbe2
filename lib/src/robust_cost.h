/// @file
/// The robust misfit of one frame against a pose, shared by the on-line estimator's
/// phase searches and the offline fit's initial grid.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace phasecast {

/// sum over the observed channels (y finite) of rho(z^2), z^2 = (y - mu - b)^2 / R:
/// rho(z^2) = log(1 + z^2 / c^2), the Cauchy cost of scale c (c2 = c^2), when `robust`;
/// else z^2 itself. y, mu, b and R have D entries (degrees, degrees^2 for R).
template <typename Frame, typename Mean>
double robust_cost(const Frame& y, const Mean& mu, const Eigen::VectorXd& b, const Eigen::VectorXd& R, bool robust,
                   double c2) {
  double cost = 0.0;
  for (Eigen::Index d = 0; d < b.size(); ++d) {
    if (!std::isfinite(y(d))) continue;
    const double e = y(d) - mu(d) - b(d);
    const double z2 = e * e / R(d);
    cost += robust ? std::log1p(z2 / c2) : z2;
  }
  return cost;
}

}  // namespace phasecast
