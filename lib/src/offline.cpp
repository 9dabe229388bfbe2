#include "phasecast/offline.h"

#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <numbers>

#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "robust_cost.h"

namespace phasecast {

namespace {


struct Pass {
  std::vector<Eigen::Vector2d> x_pred, x_filt;  // [omega, phi unwrapped]
  std::vector<Eigen::Matrix2d> P_pred, P_filt;
  double log_likelihood = 0.0;
};

/// Per-channel weights: robust (Cauchy on normalised residuals) or 1; 0 if unobserved.
double weight_of(double residual, double variance, const EstimatorConfig& c) {
  if (!c.robust) return 1.0;
  const double z2 = residual * residual / variance;
  return 1.0 / (1.0 + z2 / (c.robust_scale * c.robust_scale));
}

/// The clip and what every step of the fit reads.
struct Clip {
  const Model& model;
  const BasisTable& table;
  const Eigen::MatrixXd& Y;  // T x D, degrees (NaN unobserved)
  const EstimatorConfig& cfg;
  double dt;                 // s between frames
  ProcessNoise q;
  Eigen::Index T() const { return Y.rows(); }
  Eigen::Index D() const { return Y.cols(); }
};

/// The phase x speed grid over the whole clip (every other frame, robust cost) that
/// starts the fit: 13 speeds over the training's range, Acquisition::kInitPhases phases.
void initial_state(const Clip& c, const OfflineFit& fit, double& phi0, double& omega0) {
  Eigen::VectorXd mu(c.D()), dmu(c.D());
  auto clip_cost = [&](double phi, double omega) {
    double cost = 0.0;
    for (Eigen::Index t = 0; t < c.T(); t += 2) {
      c.table.mean(phi + omega * t * c.dt, fit.style, mu, dmu);
      cost += robust_cost(c.Y.row(t), mu, fit.offset, fit.r_deg2, c.cfg.robust, c.cfg.robust_scale * c.cfg.robust_scale);
    }
    return cost;
  };
  const Model& m = c.model;
  double best = std::numeric_limits<double>::infinity();
  phi0 = 0.0;
  omega0 = 0.5 * (m.omega_min + m.omega_max);
  const int P = Acquisition::kInitPhases, S = 13;
  for (int si = 0; si < S; ++si) {
    const double omega = m.omega_min + (m.omega_max - m.omega_min) * si / (S - 1);
    for (int pi = 0; pi < P; ++pi) {
      const double cost = clip_cost(kTwoPi * pi / P, omega);
      if (cost < best) {
        best = cost;
        phi0 = kTwoPi * pi / P;
        omega0 = omega;
      }
    }
  }
}

/// E-step, forward: the EKF on the unwrapped phase from [omega0, phi0], with the log
/// likelihood of its innovations.
Pass forward_pass(const Clip& c, const OfflineFit& fit, double phi0, double omega0) {
  const Model& m = c.model;
  Pass pass;
  Eigen::VectorXd mu(c.D()), dmu(c.D());
  Eigen::Vector2d x(omega0, phi0);
  Eigen::Matrix2d Pm = Eigen::Vector2d(std::pow(0.25 * (m.omega_max - m.omega_min), 2),
                                       std::pow(kTwoPi / Acquisition::kInitPhases, 2))
                           .asDiagonal();
  for (Eigen::Index t = 0; t < c.T(); ++t) {
    if (t > 0) {  // PhaseEkf::predict's transition, on the unwrapped phase
      x(1) += x(0) * c.dt;
      Pm = propagate_covariance(Pm, c.dt, c.q);
    }
    pass.x_pred.push_back(x);
    pass.P_pred.push_back(Pm);
    c.table.mean(x(1), fit.style, mu, dmu);
    double a = 0.0, b = 0.0, rr = 0.0, logdet_r = 0.0;
    int n = 0;
    for (Eigen::Index d = 0; d < c.D(); ++d) {
      if (!std::isfinite(c.Y(t, d))) continue;
      const double r = c.Y(t, d) - mu(d) - fit.offset(d);
      const double var = fit.r_deg2(d) / weight_of(r, fit.r_deg2(d) + dmu(d) * dmu(d) * Pm(1, 1), c.cfg);
      a += dmu(d) * dmu(d) / var;
      b += dmu(d) * r / var;
      rr += r * r / var;
      logdet_r += std::log(var);
      ++n;
    }
    if (n > 0) {  // PhaseEkf::correct's update, with the likelihood of its innovation
      const PhasePosterior post = information_update(Pm, a, b);
      const Eigen::Vector2d g(0.0, b);  // H^T R^-1 r
      // log N(r; 0, S) with S = H P H^T + R via Woodbury and the determinant lemma.
      const double m2 = rr - g.dot(post.dx);
      const double logdet_s = logdet_r + std::log(Pm.determinant()) - std::log(post.covariance.determinant());
      pass.log_likelihood += -0.5 * (m2 + logdet_s + n * std::log(kTwoPi));
      x += post.dx;
      Pm = 0.5 * (post.covariance + post.covariance.transpose());
    }
    if (c.cfg.clamp_omega) x(0) = std::clamp(x(0), 0.5 * m.omega_min, 2.0 * m.omega_max);
    pass.x_filt.push_back(x);
    pass.P_filt.push_back(Pm);
  }
  return pass;
}

/// E-step, backward: the Rauch-Tung-Striebel smoother's states.
std::vector<Eigen::Vector2d> smooth(const Pass& pass, double dt) {
  std::vector<Eigen::Vector2d> xs(pass.x_filt);
  std::vector<Eigen::Matrix2d> Ps(pass.P_filt);
  Eigen::Matrix2d A;
  A << 1.0, 0.0, dt, 1.0;
  for (auto t = static_cast<Eigen::Index>(xs.size()) - 2; t >= 0; --t) {
    const auto k = static_cast<size_t>(t);
    const Eigen::Matrix2d C = pass.P_filt[k] * A.transpose() * pass.P_pred[k + 1].inverse();
    xs[k] = pass.x_filt[k] + C * (xs[k + 1] - pass.x_pred[k + 1]);
    Ps[k] = pass.P_filt[k] + C * (Ps[k + 1] - pass.P_pred[k + 1]) * C.transpose();
  }
  return xs;
}

/// M-step (eq. 13, 24): batch normal equations at the smoothed phases, offsets and style
/// solved together as on-line (Estimator::m_step with lambda = 1): per channel b_d = (S_d
/// - C_d w) / N_d, projected out of the style's robustly weighted least squares.
void batch_m_step(const Clip& c, const std::vector<double>& smoothed, const Eigen::VectorXd& target, OfflineFit& fit) {
  const Eigen::Index T = c.T(), D = c.D();
  const int J = c.model.style_count();
  const EstimatorConfig& cfg = c.cfg;
  Eigen::MatrixXd M(D, J);
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(J, J), C = Eigen::MatrixXd::Zero(D, J), H = C;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(J), S = Eigen::VectorXd::Zero(D), n = S, L = S, LY = S;
  double info = 0.0;
  for (Eigen::Index t = 0; t < T; ++t) {
    c.table.basis(smoothed[static_cast<size_t>(t)], M);
    const Eigen::VectorXd resid = c.Y.row(t).transpose() - M * fit.style - fit.offset;
    for (Eigen::Index d = 0; d < D; ++d) {
      if (!std::isfinite(c.Y(t, d))) continue;
      const double l = weight_of(resid(d), fit.r_deg2(d), cfg) / fit.r_deg2(d);
      G += l * M.row(d).transpose() * M.row(d);
      g += l * M.row(d).transpose() * c.Y(t, d);
      info += l * M.row(d).squaredNorm() / J;
      if (!cfg.em.offsets) continue;
      H.row(d) += l * M.row(d);
      L(d) += l;
      LY(d) += l * c.Y(t, d);
      C.row(d) += M.row(d);
      S(d) += c.Y(t, d);
      n(d) += 1.0;
    }
  }
  Eigen::VectorXd N = n.array() + cfg.em.offset_prior_frames;
  if (cfg.em.offsets) {
    // The ridge as on-line; a channel grossly off on average (an Euler flip,
    // docs/algorithm.md, section 4) takes its whole mean difference.
    for (Eigen::Index d = 0; d < D; ++d)
      if (n(d) > 0 && std::abs((S(d) - C.row(d).dot(fit.style)) / n(d)) > OnlineEm::kSnapDeg) N(d) = n(d);
    // With c_d = C_d / N_d, s = S / N and Lambda_d = sum L_d N_d / n_d (the prior's
    // pseudo-frames at the channel's mean weight): G - H^T c - c^T H + c^T Lambda c and
    // g - H^T s - c^T (sum L y - Lambda s), as Estimator::m_step explains.
    const Eigen::MatrixXd cn = N.cwiseInverse().asDiagonal() * C;
    const Eigen::VectorXd s = S.cwiseQuotient(N);
    L.array() *= N.array() / n.array().max(1e-9);
    const Eigen::MatrixXd cross = (H - 0.5 * L.asDiagonal() * cn).transpose() * cn;
    G -= cross + cross.transpose();
    g.noalias() -= H.transpose() * s + cn.transpose() * (LY - L.cwiseProduct(s));
  }
  const double gamma = OnlineEm::kStylePriorFrames * info / static_cast<double>(T);
  G.diagonal().array() += gamma;
  g += gamma * target;
  fit.style = G.partialPivLu().solve(g);
  if (cfg.em.offsets) fit.offset = (S - C * fit.style).cwiseQuotient(N);
}

}  // namespace

OfflineFit fit_offline(const std::shared_ptr<const Model>& model, const BasisTable& table, const Eigen::MatrixXd& Y,
                       double rate_hz, const EstimatorConfig& cfg, int max_iterations, double tolerance) {
  const Eigen::Index T = Y.rows(), D = Y.cols();
  if (D != model->channel_count()) throw Error("fit_offline: frames have the wrong number of channels");
  if (T < 3) throw Error("fit_offline: need at least 3 frames");
  cfg.validate();
  const Clip clip{*model, table, Y, cfg, 1.0 / rate_hz, {model->q_omega * cfg.q_scale, model->q_phase * cfg.q_scale}};
  const Eigen::VectorXd target =
      cfg.em.style_prior_at_mean ? model->mean_style : Eigen::VectorXd::Zero(model->style_count());
  OfflineFit fit;
  fit.style = model->mean_style;
  fit.offset = Eigen::VectorXd::Zero(D);
  fit.r_deg2 = noise_floor_deg2(*model, cfg);
  double phi0 = 0.0, omega0 = 0.0;
  initial_state(clip, fit, phi0, omega0);
  std::vector<double> smoothed(static_cast<size_t>(T));
  double last_ll = -std::numeric_limits<double>::infinity();
  for (int it = 0; it < max_iterations; ++it) {
    const Pass pass = forward_pass(clip, fit, phi0, omega0);  // E-step
    const std::vector<Eigen::Vector2d> xs = smooth(pass, clip.dt);
    for (Eigen::Index t = 0; t < T; ++t) smoothed[static_cast<size_t>(t)] = xs[static_cast<size_t>(t)](1);
    fit.log_likelihood.push_back(pass.log_likelihood);
    fit.iterations = it + 1;
    fit.omega = pass.x_filt.back()(0);
    fit.phase = wrap_phase(pass.x_filt.back()(1));
    fit.covariance = pass.P_filt.back();
    const bool converged = it > 0 && std::abs(pass.log_likelihood - last_ll) <= tolerance * std::abs(last_ll);
    if (converged || it + 1 == max_iterations) break;
    last_ll = pass.log_likelihood;
    phi0 = xs[0](1);
    omega0 = xs[0](0);
    for (int round = 0; round < 2; ++round) batch_m_step(clip, smoothed, target, fit);  // the weights see the new fit
  }
  fit.smoothed_phase = smoothed;
  return fit;
}

void forecast_offline(const OfflineFit& fit, const Model& model, const BasisTable& table, const EstimatorConfig& cfg,
                      int steps, double dt_s, Forecast& out) {
  out.dt_s = dt_s;
  out.mean.resize(fit.offset.size(), steps);
  out.std.resize(fit.offset.size(), steps);
  PhaseEkf f;
  f.reset(fit.omega, fit.phase, fit.covariance);
  const ProcessNoise q{model.q_omega * cfg.forecast_q_scale, model.q_phase * cfg.forecast_q_scale};
  Eigen::VectorXf mu(fit.offset.size()), dmu(fit.offset.size());
  for (int k = 0; k < steps; ++k) {
    f.predict(dt_s, q);
    double latent = 0.0;
    table.mean(f.phase(), fit.style, mu.data(), dmu.data(), &latent);
    out.mean.col(k) = mu + fit.offset.cast<float>();
    out.std.col(k) = (fit.r_deg2.cast<float>().array() + static_cast<float>(latent) +
                      dmu.array().square() * static_cast<float>(f.covariance()(1, 1)))
                         .sqrt();
  }
}

}  // namespace phasecast
