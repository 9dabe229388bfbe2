#include "phasecast/factorisation.h"

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <LBFGS.h>
#include <cmath>
#include <limits>

#include "optimise.h"
#include "portable_math.h"
#include "phasecast/error.h"

namespace phasecast {

namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

Eigen::RowVectorXd flatten(const Eigen::MatrixXd& cycle) {
  const RowMajor rm = cycle;  // phase-major: element (c, d) at c * D + d
  return Eigen::Map<const Eigen::RowVectorXd>(rm.data(), rm.size());
}

Eigen::MatrixXd unflatten(const Eigen::RowVectorXd& row, Eigen::Index C, Eigen::Index D) {
  return Eigen::Map<const RowMajor>(row.data(), C, D);
}

Eigen::MatrixXd stack(const std::vector<Eigen::MatrixXd>& cycles) {
  if (cycles.empty()) throw Error("factorisation: no training cycles");
  const Eigen::Index C = cycles[0].rows(), D = cycles[0].cols();
  Eigen::MatrixXd Y(static_cast<Eigen::Index>(cycles.size()), C * D);
  for (size_t s = 0; s < cycles.size(); ++s) {
    if (cycles[s].rows() != C || cycles[s].cols() != D)
      throw Error("factorisation: cycle " + std::to_string(s) + " is " + std::to_string(cycles[s].rows()) +
                  " x " + std::to_string(cycles[s].cols()) + ", expected " + std::to_string(C) + " x " +
                  std::to_string(D));
    Y.row(static_cast<Eigen::Index>(s)) = flatten(cycles[s]);
  }
  return Y;
}

/// GPDM kernel over the rows of X (C x D), eq. 7; also returns the RBF part.
Eigen::MatrixXd gpdm_kernel(const Eigen::MatrixXd& X, const GpHyper& a, Eigen::MatrixXd& rbf) {
  const Eigen::VectorXd sq = X.rowwise().squaredNorm();
  const Eigen::MatrixXd gram = X * X.transpose();
  const Eigen::MatrixXd dist2 = ((-2.0 * gram).colwise() + sq).rowwise() + sq.transpose();
  rbf = (a.signal_variance * portable::exp(-0.5 * a.inv_length_sq * dist2.array().max(0.0))).matrix();
  Eigen::MatrixXd K = rbf + a.linear_variance * gram;
  K.diagonal().array() += 1.0 / a.noise_precision;
  return K;
}

/// Rows of B shifted one phase forward with wrap: Xout.row(c) = B.row((c + 1) % C).
Eigen::MatrixXd next_rows(const Eigen::MatrixXd& B) {
  const Eigen::Index C = B.rows();
  Eigen::MatrixXd out(C, B.cols());
  out.topRows(C - 1) = B.bottomRows(C - 1);
  out.row(C - 1) = B.row(0);
  return out;
}

/// GPDM negative log prior of one basis (eq. 7, 9) and its gradient dB (C x D).
double gpdm_term(const Eigen::MatrixXd& B, const GpHyper& a, Eigen::MatrixXd& dB) {
  const Eigen::Index C = B.rows(), D = B.cols();
  Eigen::MatrixXd rbf;
  const Eigen::MatrixXd K = gpdm_kernel(B, a, rbf);
  const Eigen::LLT<Eigen::MatrixXd> llt(K);
  if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  const Eigen::MatrixXd Xout = next_rows(B);
  const Eigen::MatrixXd KiX = llt.solve(Xout);  // K^-1 Xout
  const double logdet = 2.0 * portable::log(llt.matrixL().toDenseMatrix().diagonal().array()).sum();
  const double value = 0.5 * static_cast<double>(D) * logdet + 0.5 * (Xout.array() * KiX.array()).sum();
  // d value / dK = 1/2 (D K^-1 - K^-1 Xout Xout^T K^-1) =: G (symmetric).
  const Eigen::MatrixXd Kinv = llt.solve(Eigen::MatrixXd::Identity(C, C));
  const Eigen::MatrixXd G = 0.5 * (static_cast<double>(D) * Kinv - KiX * KiX.transpose());
  // Through K(Xin): RBF part  -2 a2 (diag(E 1) B - E B) with E = G o rbf; linear part 2 a3 G B.
  const Eigen::MatrixXd E = G.cwiseProduct(rbf);
  dB = -2.0 * a.inv_length_sq * (E.rowwise().sum().asDiagonal() * B - E * B) +
       2.0 * a.linear_variance * (G * B);
  // Through Xout: d value / dXout = K^-1 Xout, and Xout row c is B row c + 1.
  dB.bottomRows(C - 1) += KiX.topRows(C - 1);
  dB.row(0) += KiX.row(C - 1);
  return value;
}

}  // namespace

Eigen::MatrixXd BilinearFactors::reconstruct(int s) const {
  Eigen::MatrixXd Y = Eigen::MatrixXd::Zero(bases[0].rows(), bases[0].cols());
  for (int j = 0; j < style_count(); ++j) Y += styles(s, j) * bases[static_cast<size_t>(j)];
  return Y;
}

void BilinearFactors::normalise() {
  for (int j = 0; j < style_count(); ++j) {
    const double n = bases[static_cast<size_t>(j)].norm();
    if (n <= 0) continue;
    bases[static_cast<size_t>(j)] /= n;
    styles.col(j) *= n;
  }
}

BilinearFactors factorise_svd(const std::vector<Eigen::MatrixXd>& cycles, int J) {
  const Eigen::MatrixXd Y = stack(cycles);
  const Eigen::Index S = Y.rows(), C = cycles[0].rows(), D = cycles[0].cols();
  if (J < 1 || J > S)
    throw Error("factorisation: " + std::to_string(J) + " style components requested but only " +
                std::to_string(S) + " training trials (need 1 <= J <= trials)");
  // S x S Gram eigen-problem would do too; BDCSVD on the thin S x CD matrix is exact and cheap.
  Eigen::BDCSVD<Eigen::MatrixXd> svd(Y, Eigen::ComputeThinU | Eigen::ComputeThinV);
  BilinearFactors f;
  f.singular_values = svd.singularValues();
  f.styles = svd.matrixU().leftCols(J) * svd.singularValues().head(J).asDiagonal();
  for (int j = 0; j < J; ++j) {
    // Fix the SVD's sign freedom: the mean style weight of every component is >= 0.
    Eigen::RowVectorXd v = svd.matrixV().col(j).transpose();
    if (f.styles.col(j).sum() < 0) {
      f.styles.col(j) *= -1.0;
      v *= -1.0;
    }
    f.bases.push_back(unflatten(v, C, D));
  }
  return f;
}

// ------------------------------------------------------------------------ MAP objective

MapObjective::MapObjective(const std::vector<Eigen::MatrixXd>& cycles, int styles, double noise_variance,
                           double style_precision, std::vector<GpHyper> alpha)
    : Y_(stack(cycles)),
      S_(Y_.rows()),
      C_(cycles[0].rows()),
      D_(cycles[0].cols()),
      J_(styles),
      sigma2_(noise_variance),
      gamma_(style_precision),
      alpha_(std::move(alpha)) {
  if (static_cast<Eigen::Index>(alpha_.size()) != J_) throw Error("MapObjective: one alpha per basis expected");
}

namespace {

// Data-scaled choices (docs/algorithm.md: the paper fixes alpha by hand; we scale it to each
// basis so the prior means the same whatever the units):
//  - sigma^2: mean squared SVD residual per element, floored at 1e-4 of the data's second
//    moment (with J = S the SVD fits exactly and the prior would otherwise be ignored);
//  - gamma: a weak style prior, 1 / (100 * mean w^2);
//  - alpha_j: a1 = mean square of the basis entries, a2 = 1 / mean squared distance
//    between rows, a3 = 0.1 a1 / mean squared row norm, 1/a4 = 0.01 a1.
std::vector<GpHyper> scaled_alpha(const BilinearFactors& init) {
  std::vector<GpHyper> alpha;
  for (const auto& B : init.bases) {
    const Eigen::Index C = B.rows();
    const double a1 = std::max(B.array().square().mean(), 1e-300);
    double dist2 = 0.0;
    for (Eigen::Index a = 0; a < C; ++a)
      for (Eigen::Index b = 0; b < C; ++b) dist2 += (B.row(a) - B.row(b)).squaredNorm();
    dist2 = std::max(dist2 / static_cast<double>(C * (C - 1)), 1e-300);
    const double row2 = std::max(B.rowwise().squaredNorm().mean(), 1e-300);
    alpha.push_back(GpHyper{a1, 1.0 / dist2, 0.1 * a1 / row2, 1.0 / (0.01 * a1)});
  }
  return alpha;
}

double residual_variance(const std::vector<Eigen::MatrixXd>& cycles, const BilinearFactors& f) {
  double sum = 0.0, second = 0.0;
  Eigen::Index n = 0;
  for (size_t s = 0; s < cycles.size(); ++s) {
    sum += (cycles[s] - f.reconstruct(static_cast<int>(s))).squaredNorm();
    second += cycles[s].squaredNorm();
    n += cycles[s].size();
  }
  return std::max(sum / static_cast<double>(n), 1e-4 * second / static_cast<double>(n));
}

}  // namespace

MapObjective::MapObjective(const std::vector<Eigen::MatrixXd>& cycles, const BilinearFactors& init)
    : MapObjective(cycles, init.style_count(), residual_variance(cycles, init),
                   1.0 / (100.0 * std::max(init.styles.array().square().mean(), 1e-300)),
                   scaled_alpha(init)) {}

Eigen::VectorXd MapObjective::pack(const BilinearFactors& f) const {
  Eigen::VectorXd x(S_ * J_ + J_ * C_ * D_);
  x.head(S_ * J_) = Eigen::Map<const Eigen::VectorXd>(f.styles.data(), S_ * J_);
  for (Eigen::Index j = 0; j < J_; ++j)
    x.segment(S_ * J_ + j * C_ * D_, C_ * D_) =
        Eigen::Map<const Eigen::VectorXd>(f.bases[static_cast<size_t>(j)].data(), C_ * D_);
  return x;
}

void MapObjective::unpack(const Eigen::VectorXd& x, BilinearFactors& f) const {
  f.styles = Eigen::Map<const Eigen::MatrixXd>(x.data(), S_, J_);
  f.bases.resize(static_cast<size_t>(J_));
  for (Eigen::Index j = 0; j < J_; ++j)
    f.bases[static_cast<size_t>(j)] = Eigen::Map<const Eigen::MatrixXd>(x.data() + S_ * J_ + j * C_ * D_, C_, D_);
}

double MapObjective::operator()(const Eigen::VectorXd& x, Eigen::VectorXd& grad) const {
  grad.resize(x.size());
  const Eigen::Map<const Eigen::MatrixXd> W(x.data(), S_, J_);
  Eigen::MatrixXd Bflat(J_, C_ * D_);  // row j = Ybar_j flattened phase-major
  std::vector<Eigen::MatrixXd> bases(static_cast<size_t>(J_));
  for (Eigen::Index j = 0; j < J_; ++j) {
    bases[static_cast<size_t>(j)] = Eigen::Map<const Eigen::MatrixXd>(x.data() + S_ * J_ + j * C_ * D_, C_, D_);
    Bflat.row(j) = flatten(bases[static_cast<size_t>(j)]);
  }
  const Eigen::MatrixXd R = Y_ - W * Bflat;
  double value = 0.5 / sigma2_ * R.squaredNorm() + 0.5 * gamma_ * W.squaredNorm();
  Eigen::Map<Eigen::MatrixXd> dW(grad.data(), S_, J_);
  dW = -(1.0 / sigma2_) * R * Bflat.transpose() + gamma_ * W;
  const Eigen::MatrixXd dBflat = -(1.0 / sigma2_) * W.transpose() * R;
  for (Eigen::Index j = 0; j < J_; ++j) {
    Eigen::MatrixXd dB;
    value += gpdm_term(bases[static_cast<size_t>(j)], alpha_[static_cast<size_t>(j)], dB);
    dB += unflatten(dBflat.row(j), C_, D_);
    Eigen::Map<Eigen::MatrixXd>(grad.data() + S_ * J_ + j * C_ * D_, C_, D_) = dB;
  }
  return value;
}

MapReport refine_map(BilinearFactors& factors, const std::vector<Eigen::MatrixXd>& cycles, int max_iterations) {
  const MapObjective objective(cycles, factors);
  Eigen::VectorXd x = objective.pack(factors), grad;
  MapReport report;
  report.noise_variance = objective.noise_variance();
  report.objective_before = objective(x, grad);

  LBFGSpp::LBFGSParam<double> param;
  param.max_iterations = max_iterations;
  param.epsilon = 1e-8;
  param.epsilon_rel = 1e-7;
  param.past = 5;
  param.delta = 1e-10;
  LBFGSpp::LBFGSSolver<double> solver(param);
  const detail::Minimum best = detail::minimise_keeping_best(solver, objective, x, max_iterations);
  objective.unpack(best.x, factors);
  report.iterations = best.iterations;
  report.objective_after = best.value;
  factors.normalise();
  return report;
}

}  // namespace phasecast
