#include "phasecast/gp.h"

#include <Eigen/Cholesky>
#include <LBFGSB.h>
#include <cmath>
#include <numbers>

#include "optimise.h"
#include "portable_math.h"
#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

namespace {


double grid_phase(Eigen::Index c, Eigen::Index C) { return kTwoPi * static_cast<double>(c) / static_cast<double>(C); }

/// cos of the phase difference between grid points: depends on (a - b) mod C only.
Eigen::MatrixXd grid_cos(Eigen::Index C) {
  Eigen::MatrixXd cosd(C, C);
  for (Eigen::Index a = 0; a < C; ++a)
    for (Eigen::Index b = 0; b < C; ++b) cosd(a, b) = portable::cos(grid_phase(a - b, C));
  return cosd;
}

struct KernelParts {
  Eigen::MatrixXd rbf;     // b1 exp(-b2/2 |x-x'|^2)
  Eigen::MatrixXd dist2;   // |x - x'|^2 = 2 - 2 cos d
  Eigen::MatrixXd linear;  // b3 cos d
  Eigen::MatrixXd K;       // rbf + linear + I / b4
};

KernelParts grid_kernel(const GpHyper& h, Eigen::Index C) {
  KernelParts p;
  const Eigen::MatrixXd cosd = grid_cos(C);
  p.dist2 = (2.0 - 2.0 * cosd.array()).matrix();
  p.rbf = (h.signal_variance * portable::exp(-0.5 * h.inv_length_sq * p.dist2.array())).matrix();
  p.linear = h.linear_variance * cosd;
  p.K = p.rbf + p.linear;
  p.K.diagonal().array() += 1.0 / h.noise_precision;
  return p;
}

Eigen::LLT<Eigen::MatrixXd> factor(const Eigen::MatrixXd& K) {
  Eigen::LLT<Eigen::MatrixXd> llt(K);
  if (llt.info() != Eigen::Success) throw Error("GP kernel matrix is not positive definite");
  return llt;
}

}  // namespace

double phase_kernel(const GpHyper& h, double phi_a, double phi_b) {
  const double cosd = portable::cos(phi_a - phi_b);
  return h.signal_variance * portable::exp(-0.5 * h.inv_length_sq * (2.0 - 2.0 * cosd)) +
         h.linear_variance * cosd;
}

double gp_log_marginal_likelihood(const Eigen::MatrixXd& Y, const GpHyper& h, Eigen::Vector4d* dlog) {
  const Eigen::Index C = Y.rows(), D = Y.cols();
  const KernelParts p = grid_kernel(h, C);
  const auto llt = factor(p.K);
  const Eigen::MatrixXd A = llt.solve(Y);  // K^-1 Y
  const double logdet = 2.0 * portable::log(llt.matrixL().toDenseMatrix().diagonal().array()).sum();
  const double value = -0.5 * D * logdet - 0.5 * (Y.array() * A.array()).sum() -
                       0.5 * static_cast<double>(C * D) * portable::log(kTwoPi);
  if (dlog) {
    // dL/dtheta = 1/2 tr((A A^T - D K^-1) dK/dtheta)
    const Eigen::MatrixXd Kinv = llt.solve(Eigen::MatrixXd::Identity(C, C));
    const Eigen::MatrixXd G = A * A.transpose() - static_cast<double>(D) * Kinv;
    auto half_trace = [&](const Eigen::MatrixXd& dK) { return 0.5 * (G.array() * dK.array()).sum(); };
    (*dlog)(0) = half_trace(p.rbf);
    (*dlog)(1) = half_trace((p.rbf.array() * (-0.5 * h.inv_length_sq) * p.dist2.array()).matrix());
    (*dlog)(2) = half_trace(p.linear);
    (*dlog)(3) = -0.5 * G.trace() / h.noise_precision;
  }
  return value;
}

GpHyper fit_gp_hyper(const Eigen::MatrixXd& Y) {
  const double v = std::max(Y.array().square().mean(), 1e-300);
  auto unpack = [](const Eigen::VectorXd& x) {
    return GpHyper{portable::exp(x(0)), portable::exp(x(1)), portable::exp(x(2)), portable::exp(x(3))};
  };
  // Bounds on the log parameters, relative to the targets' second moment v.
  Eigen::VectorXd lb(4), ub(4), x(4);
  lb << portable::log(1e-4 * v), portable::log(1e-2), portable::log(1e-8 * v), portable::log(1.0 / v);
  ub << portable::log(1e3 * v), portable::log(1e3), portable::log(1e3 * v), portable::log(1e8 / v);
  x << portable::log(v), portable::log(1.0), portable::log(1e-2 * v), portable::log(1e4 / v);

  auto objective = [&](const Eigen::VectorXd& z, Eigen::VectorXd& grad) {
    Eigen::Vector4d g;
    double value = 0;
    try {
      value = gp_log_marginal_likelihood(Y, unpack(z), &g);
    } catch (const Error&) {
      grad.setZero();
      return 1e300;  // not positive definite: reject the step
    }
    grad = -g;
    return -value;
  };
  LBFGSpp::LBFGSBParam<double> param;
  param.max_iterations = 200;
  param.epsilon = 1e-6;
  param.epsilon_rel = 1e-8;
  param.past = 3;
  param.delta = 1e-10;
  LBFGSpp::LBFGSBSolver<double> solver(param);
  return unpack(detail::minimise_keeping_best(solver, objective, x, param.max_iterations, lb, ub).x);
}

PhaseGp::PhaseGp(const GpHyper& hyper, const Eigen::MatrixXd& targets) : hyper_(hyper) {
  const Eigen::Index C = targets.rows();
  const auto llt = factor(grid_kernel(hyper, C).K);
  weights_ = llt.solve(targets);
  k_inverse_ = llt.solve(Eigen::MatrixXd::Identity(C, C));
}

PhaseGp PhaseGp::from_weights(const GpHyper& hyper, Eigen::MatrixXd weights) {
  if (weights.rows() < 2) throw Error("PhaseGp: need at least 2 phases, got " + std::to_string(weights.rows()));
  PhaseGp gp;
  gp.hyper_ = hyper;
  const Eigen::Index C = weights.rows();
  gp.k_inverse_ = factor(grid_kernel(hyper, C).K).solve(Eigen::MatrixXd::Identity(C, C));
  gp.weights_ = std::move(weights);
  return gp;
}

Eigen::VectorXd PhaseGp::kernel_vector(double phi) const {
  const Eigen::Index C = weights_.rows();
  Eigen::VectorXd k(C);
  for (Eigen::Index c = 0; c < C; ++c) k(c) = phase_kernel(hyper_, phi, grid_phase(c, C));
  return k;
}

Eigen::VectorXd PhaseGp::mean(double phi) const { return weights_.transpose() * kernel_vector(phi); }

Eigen::VectorXd PhaseGp::dmean_dphi(double phi) const {
  // d/dphi of b1 exp(-b2 (1 - cos d)) + b3 cos d, d = phi - phi_c:
  //   -b1 b2 sin d exp(-b2 (1 - cos d)) - b3 sin d
  const Eigen::Index C = weights_.rows();
  Eigen::VectorXd dk(C);
  for (Eigen::Index c = 0; c < C; ++c) {
    const double d = phi - grid_phase(c, C);
    const double s = portable::sin(d), co = portable::cos(d);
    dk(c) = -hyper_.signal_variance * hyper_.inv_length_sq * s * portable::exp(-hyper_.inv_length_sq * (1.0 - co)) -
            hyper_.linear_variance * s;
  }
  return weights_.transpose() * dk;
}

double PhaseGp::variance(double phi) const {
  const Eigen::VectorXd k = kernel_vector(phi);
  const double prior = hyper_.signal_variance + hyper_.linear_variance;
  return std::max(0.0, prior - k.dot(k_inverse_ * k));
}

}  // namespace phasecast
