#include "phasecast/filter.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "phasecast/error.h"

namespace phasecast {

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;
}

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

void PhaseEkf::predict(double dt_s, const ProcessNoise& noise) {
  if (!(dt_s >= 0.0)) throw Error("PhaseEkf::predict: dt must be >= 0 s, got " + std::to_string(dt_s));
  phi_ = wrap_phase(phi_ + omega_ * dt_s);
  Eigen::Matrix2d A;
  A << 1.0, 0.0, dt_s, 1.0;
  P_ = A * P_ * A.transpose();
  P_(0, 0) += noise.q_omega * dt_s;
  P_(1, 1) += noise.q_phase * dt_s;
}

Correction PhaseEkf::correct(const Eigen::Ref<const Eigen::VectorXd>& r, const Eigen::Ref<const Eigen::VectorXd>& h,
                             const Eigen::Ref<const Eigen::VectorXd>& r_inv, double gate) {
  Correction c;
  // Sufficient statistics of the observed channels: H^T R^-1 H has only the (phi, phi)
  // entry a = sum h^2 / R; H^T R^-1 r only the phi entry b = sum h r / R.
  double a = 0.0, b = 0.0, rr = 0.0;
  for (Eigen::Index d = 0; d < r.size(); ++d) {
    if (!(r_inv(d) > 0.0)) continue;
    ++c.channels;
    a += h(d) * h(d) * r_inv(d);
    b += h(d) * r(d) * r_inv(d);
    rr += r(d) * r(d) * r_inv(d);
  }
  if (c.channels == 0) return c;  // nothing observed: prediction only
  const Eigen::Matrix2d info = P_.inverse();
  Eigen::Matrix2d post_info = info;
  post_info(1, 1) += a;
  const Eigen::Matrix2d post = post_info.inverse();
  const Eigen::Vector2d g(0.0, b);  // H^T R^-1 r
  // Woodbury: r^T (H P H^T + R)^-1 r = r^T R^-1 r - g^T (P^-1 + H^T R^-1 H)^-1 g.
  c.mahalanobis2 = rr - g.dot(post * g);
  if (gate > 0.0 && c.mahalanobis2 > gate) return c;
  const Eigen::Vector2d dx = post * g;
  omega_ += dx(0);
  phi_ = wrap_phase(phi_ + dx(1));
  P_ = 0.5 * (post + post.transpose());
  c.accepted = true;
  return c;
}

void PhaseEkf::clamp_omega(double lo, double hi) { omega_ = std::clamp(omega_, lo, hi); }

}  // namespace phasecast
