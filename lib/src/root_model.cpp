#include "phasecast/root_model.h"

#include <fmt/format.h>

#include <cmath>

#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

void RootModel::mean(double phi, double omega_rad_s, Eigen::Ref<Eigen::VectorXd> out) const {
  if (out.size() != kRootMotionChannels)
    throw Error(fmt::format("RootModel::mean: the output has {} entries, expected {}", out.size(), kRootMotionChannels));
  if (bases.size() != static_cast<size_t>(kBases))
    throw Error(fmt::format("RootModel::mean: the root model has {} bases, expected {}", bases.size(), kBases));
  if (!std::isfinite(phi) || !std::isfinite(omega_rad_s))
    throw Error(fmt::format("RootModel::mean: the phase ({}) and the cadence ({}) must be finite", phi, omega_rad_s));
  const int C = phases();
  double x = phi / kTwoPi * C;  // (1): between grid phases c and c + 1, linearly
  x -= C * std::floor(x / C);
  const int c0 = static_cast<int>(x) % C, c1 = (c0 + 1) % C;
  const double a = x - std::floor(x);
  const double weight[kBases] = {1.0, omega_rad_s, omega_rad_s * omega_rad_s};
  out.setZero();
  for (int k = 0; k < kBases; ++k)
    out += weight[k] * ((1.0 - a) * bases[static_cast<size_t>(k)].row(c0) + a * bases[static_cast<size_t>(k)].row(c1)).transpose();
}

void RootModel::validate(int joints) const {
  auto bad = [](const std::string& what) { throw Error("root motion: " + what); };
  if (static_cast<int>(bases.size()) != kBases) bad(fmt::format("{} bases, expected {}", bases.size(), kBases));
  for (size_t j = 0; j < bases.size(); ++j) {
    if (bases[j].rows() < 2 || bases[j].rows() != bases.front().rows() || bases[j].cols() != kRootMotionChannels)
      bad(fmt::format("basis {} is {} x {}, expected C x {} alike", j, bases[j].rows(), bases[j].cols(), kRootMotionChannels));
    if (!bases[j].allFinite()) bad(fmt::format("basis {} has a value that is not finite", j));
  }
  if (noise_var.size() != kRootMotionChannels || !noise_var.allFinite() || noise_var.minCoeff() < 0.0)
    bad("noise variances must be 6 finite values >= 0");
  if (frame.joint < 0 || frame.joint >= joints) bad(fmt::format("body root joint {} is not one of the {} joints", frame.joint, joints));
  const double unit = std::max(std::abs(frame.forward_local.norm() - 1.0), std::abs(frame.lateral_local.norm() - 1.0));
  if (!(unit < 1e-6) || !(std::abs(frame.forward_local.dot(frame.lateral_local)) < 1e-6))
    bad(fmt::format("forward and lateral axes must be unit and orthogonal (|f| {:.6g}, |l| {:.6g}, f.l {:.3g})",
                    frame.forward_local.norm(), frame.lateral_local.norm(), frame.forward_local.dot(frame.lateral_local)));
}

}  // namespace phasecast
