#include "phasecast/root_model.h"

#include <fmt/format.h>

#include <cmath>

#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

void RootModel::mean(double phi, const Eigen::VectorXd& style, Eigen::Ref<Eigen::VectorXd> out) const {
  if (out.size() != kRootMotionChannels)
    throw Error(fmt::format("RootModel::mean: the output has {} entries, expected {}", out.size(), kRootMotionChannels));
  if (style.size() + 1 != static_cast<Eigen::Index>(bases.size()))
    throw Error(fmt::format("RootModel::mean: style has {} entries, the root model {} bases (J + 1)", style.size(),
                            bases.size()));
  if (!std::isfinite(phi)) throw Error("RootModel::mean: the phase is not finite");
  const int C = phases();
  double x = phi / kTwoPi * C;  // (1): between grid phases c and c + 1, linearly
  x -= C * std::floor(x / C);
  const int c0 = static_cast<int>(x) % C, c1 = (c0 + 1) % C;
  const double a = x - std::floor(x);
  out.noalias() = ((1.0 - a) * bases[0].row(c0) + a * bases[0].row(c1)).transpose();
  for (size_t j = 1; j < bases.size(); ++j)
    out += style(static_cast<Eigen::Index>(j - 1)) * ((1.0 - a) * bases[j].row(c0) + a * bases[j].row(c1)).transpose();
}

void RootModel::validate(int J, int joints) const {
  auto bad = [](const std::string& what) { throw Error("root motion: " + what); };
  if (static_cast<int>(bases.size()) != J + 1) bad(fmt::format("{} bases, expected J + 1 = {}", bases.size(), J + 1));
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
