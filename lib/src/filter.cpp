#include "phasecast/filter.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

double wrap_phase_far(double phi) {
  double w = std::fmod(phi, kTwoPi);
  if (w < 0.0) w += kTwoPi;
  return w >= kTwoPi ? 0.0 : w;  // fmod of a value just below 0 can round up to 2 pi
}

void PhaseEkf::reset(double omega, double phi, const Eigen::Matrix2d& covariance) {
  omega_ = omega;
  phi_ = wrap_phase(phi);
  P_ = covariance;
}

Eigen::Matrix2d propagate_covariance(const Eigen::Matrix2d& P, double dt_s, const ProcessNoise& noise) {
  Eigen::Matrix2d A;
  A << 1.0, 0.0, dt_s, 1.0;
  Eigen::Matrix2d out = A * P * A.transpose();
  out(0, 0) += noise.q_omega * dt_s;
  out(1, 1) += noise.q_phase * dt_s;
  return out;
}

PhasePosterior information_update(const Eigen::Matrix2d& P_prior, double a, double b) {
  // (P^-1 + H^T R^-1 H)^-1 with H^T R^-1 H = [[0, 0], [0, a]]: a 2 x 2 inverse, not D x D.
  Eigen::Matrix2d post_info = P_prior.inverse();
  post_info(1, 1) += a;
  PhasePosterior p;
  p.covariance = post_info.inverse();
  p.dx = p.covariance * Eigen::Vector2d(0.0, b);  // K r = P+ H^T R^-1 r
  return p;
}

void PhaseEkf::predict(double dt_s, const ProcessNoise& noise) {
  if (!(dt_s >= 0.0)) throw Error("PhaseEkf::predict: dt must be >= 0 s, got " + std::to_string(dt_s));
  phi_ = wrap_phase(phi_ + omega_ * dt_s);
  P_ = propagate_covariance(P_, dt_s, noise);
}

int PhaseEkf::correct(const Eigen::Ref<const Eigen::VectorXd>& r, const Eigen::Ref<const Eigen::VectorXd>& h,
                      const Eigen::Ref<const Eigen::VectorXd>& r_inv) {
  // Sufficient statistics of the observed channels: H^T R^-1 H has only the (phi, phi)
  // entry a = sum h^2 / R; H^T R^-1 r only the phi entry b = sum h r / R.
  double a = 0.0, b = 0.0;
  int channels = 0;
  for (Eigen::Index d = 0; d < r.size(); ++d) {
    if (!(r_inv(d) > 0.0)) continue;
    ++channels;
    a += h(d) * h(d) * r_inv(d);
    b += h(d) * r(d) * r_inv(d);
  }
  if (channels == 0) return 0;  // nothing observed: prediction only
  const PhasePosterior post = information_update(P_, a, b);
  omega_ += post.dx(0);
  phi_ = wrap_phase(phi_ + post.dx(1));
  P_ = 0.5 * (post.covariance + post.covariance.transpose());
  return channels;
}

void PhaseEkf::clamp_omega(double lo, double hi) { omega_ = std::clamp(omega_, lo, hi); }

}  // namespace phasecast
