/// @file
/// Running an LBFGSpp solver while keeping the best point seen (private to lib/).
#pragma once

#include <Eigen/Core>
#include <exception>
#include <limits>

namespace phasecast::detail {

struct Minimum {
  Eigen::VectorXd x;
  double value = std::numeric_limits<double>::infinity();
  int iterations = 0;
};

/// Minimise `f(x, grad)` from `x` with an LBFGSpp solver (`bounds...` = lb, ub for
/// L-BFGS-B). The line search may stop on a trial point or throw when it cannot
/// improve near the optimum, so the best point evaluated is returned, not the last.
template <typename Solver, typename F, typename... Bounds>
Minimum minimise_keeping_best(Solver& solver, F&& f, Eigen::VectorXd x, int max_iterations,
                              const Bounds&... bounds) {
  Minimum best{x, std::numeric_limits<double>::infinity(), 0};
  auto tracked = [&](const Eigen::VectorXd& z, Eigen::VectorXd& grad) {
    const double v = f(z, grad);
    if (v < best.value) {
      best.value = v;
      best.x = z;
    }
    return v;
  };
  double fx = 0;
  try {
    best.iterations = solver.minimize(tracked, x, fx, bounds...);
  } catch (const std::exception&) {
    best.iterations = max_iterations;
  }
  return best;
}

}  // namespace phasecast::detail
