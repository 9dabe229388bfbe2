#include "phasecast/basis.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <utility>

#include "kernel.h"
#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "phasecast/filter.h"

namespace phasecast {

BasisTable::BasisTable(const Model& model, int nodes)
    : nodes_(nodes), styles_(model.style_count()), step_(kTwoPi / nodes) {
  if (nodes < 8) throw Error("BasisTable: need at least 8 nodes, got " + std::to_string(nodes));
  const int D = model.channel_count(), J = styles_;
  values_.resize(D, static_cast<Eigen::Index>(nodes) * J);
  variance_.resize(J, nodes);
  for (int g = 0; g < nodes; ++g) {
    const double phi = g * step_;
    for (int j = 0; j < J; ++j) {
      const PhaseGp& gp = model.bases[static_cast<size_t>(j)];
      values_.col(static_cast<Eigen::Index>(g) * J + j) = gp.mean(phi).cast<float>();
      variance_(j, g) = gp.variance(phi);
    }
  }
}

namespace {
/// The interpolation cell of phi on a table of `nodes` nodes `step` rad apart: the two
/// nodes' indices and the position between them, [0, 1).
struct Node {
  Eigen::Index left, right;
  double t;
};
inline Node node_at(double phi, double step, Eigen::Index nodes) {
  const double u = wrap_phase(phi) / step;
  auto g = static_cast<Eigen::Index>(u);
  if (g >= nodes) g = nodes - 1;  // phi rounding to 2 pi
  return {g, g + 1 == nodes ? 0 : g + 1, u - static_cast<double>(g)};
}
}  // namespace

BasisTable::Cell BasisTable::locate(double phi) const {
  const Node n = node_at(phi, step_, nodes_);
  return {n.left * styles_, n.right * styles_, n.t};
}

void BasisTable::basis(double phi, Eigen::Ref<Eigen::MatrixXd> M) const {
  const Cell c = locate(phi);
  const auto V0 = values_.middleCols(c.left, styles_), V1 = values_.middleCols(c.right, styles_);
  M = ((1.0 - c.t) * V0.cast<double>() + c.t * V1.cast<double>());
}

namespace {
constexpr int kUnrolled = 8;  // styles combined per pass over the channels

/// m (+)= sum_j w_j (v0_j + t (v1_j - v0_j)), dm (+)= sum_j w_j (v1_j - v0_j) / step over
/// D channels, v0_j and v1_j column j of the two nodes' D x J blocks. Summed as a + t b
/// with a = sum_j w_j v0_j and b = sum_j w_j (v1_j - v0_j): three operations per style
/// and channel (weights on each node took four). With J known at compile time the
/// channel loop runs once with the style sum unrolled inside (one store per output
/// instead of J read-modify-write passes).
/// (Inlined into each kernel, so that it is compiled for the kernel's target.)
template <int J, bool kAccumulate, typename T>
[[gnu::always_inline]] inline void combine_channels(const float* __restrict v0, const float* __restrict v1,
                                                    Eigen::Index D, const T* w, T t, T inv_step, T* __restrict m,
                                                    T* __restrict dm) {
  for (Eigen::Index d = 0; d < D; ++d) {
    T a = T(0), b = T(0);
    for (int j = 0; j < J; ++j) {
      const T x0 = v0[j * D + d], x1 = v1[j * D + d];
      a += w[j] * x0;
      b += w[j] * (x1 - x0);
    }
    m[d] = (kAccumulate ? m[d] : T(0)) + (a + t * b);
    dm[d] = (kAccumulate ? dm[d] : T(0)) + b * inv_step;
  }
}

template <int J, bool kAccumulate, typename T>
PHASECAST_HOT_KERNEL void combine(const float* __restrict v0, const float* __restrict v1, Eigen::Index D, const T* w,
                                  T t, T inv_step, T* __restrict m, T* __restrict dm) {
  combine_channels<J, kAccumulate, T>(v0, v1, D, w, t, inv_step, m, dm);
}

/// sum_j w_j^2 s_j(phi) between nodes g0 and g1 of the J x G variance table.
[[gnu::always_inline]] inline double latent_sum(const double* variance, int J, Eigen::Index g0, Eigen::Index g1,
                                                double t, const double* w) {
  double v = 0.0;
  for (int j = 0; j < J; ++j) v += w[j] * w[j] * ((1.0 - t) * variance[g0 * J + j] + t * variance[g1 * J + j]);
  return v;
}

/// The forecast's steps (BasisTable::mean_steps) for J <= kUnrolled styles, the step loop
/// inside the kernel: per step the cell and combine<J>'s channel loop,
/// with exactly mean<float>'s arithmetic.
template <int J>
PHASECAST_HOT_KERNEL void combine_steps(const float* __restrict values, const double* __restrict variance,
                                        Eigen::Index D, Eigen::Index nodes, double step, double phi0, double dphi,
                                        int steps, const double* __restrict w, float* __restrict m,
                                        float* __restrict dm, double* __restrict latent) {
  float wf[J];
  for (int j = 0; j < J; ++j) wf[j] = static_cast<float>(w[j]);
  const auto inv_step = static_cast<float>(1.0 / step);
  for (int k = 0; k < steps; ++k) {
    const Node c = node_at(phi0 + dphi * (k + 1), step, nodes);
    latent[k] = latent_sum(variance, J, c.left, c.right, c.t, w);
    const Eigen::Index at = static_cast<Eigen::Index>(k) * D;
    combine_channels<J, false, float>(values + c.left * J * D, values + c.right * J * D, D, wf, static_cast<float>(c.t),
                                      inv_step, m + at, dm + at);
  }
}

using CombineSteps = void (*)(const float*, const double*, Eigen::Index, Eigen::Index, double, double, double, int,
                              const double*, float*, float*, double*);
template <int... I>
constexpr std::array<CombineSteps, sizeof...(I)> combine_steps_table(std::integer_sequence<int, I...>) {
  return {&combine_steps<I + 1>...};
}

template <typename T>
using Combine = void (*)(const float*, const float*, Eigen::Index, const T*, T, T, T*, T*);

/// combine<n, kAccumulate> for n = 1..kUnrolled, indexed by n - 1.
template <bool kAccumulate, typename T, int... I>
constexpr std::array<Combine<T>, sizeof...(I)> combine_table(std::integer_sequence<int, I...>) {
  return {&combine<I + 1, kAccumulate, T>...};
}
}  // namespace

template <typename T>
void BasisTable::mean(double phi, const Eigen::Ref<const Eigen::VectorXd>& style, T* __restrict m, T* __restrict dm,
                      double* latent) const {
  // The hot path of every update and forecast step: one pass over the two nodes'
  // D x J blocks per kUnrolled styles, accumulating the value and the phase derivative.
  static constexpr auto kStore = combine_table<false, T>(std::make_integer_sequence<int, kUnrolled>());
  static constexpr auto kAdd = combine_table<true, T>(std::make_integer_sequence<int, kUnrolled>());
  const Cell c = locate(phi);
  const Eigen::Index D = values_.rows();
  for (int first = 0; first < styles_; first += kUnrolled) {
    const int n = std::min(kUnrolled, styles_ - first);
    T w[kUnrolled];
    for (int j = 0; j < n; ++j) w[j] = static_cast<T>(style(first + j));
    const float* v0 = values_.data() + (c.left + first) * D;
    const float* v1 = values_.data() + (c.right + first) * D;
    (first == 0 ? kStore : kAdd)[static_cast<size_t>(n - 1)](v0, v1, D, w, static_cast<T>(c.t),
                                                             static_cast<T>(1.0 / step_), m, dm);
  }
  if (latent) *latent = latent_at(c, style);
}

template void BasisTable::mean<double>(double, const Eigen::Ref<const Eigen::VectorXd>&, double*, double*,
                                       double*) const;
template void BasisTable::mean<float>(double, const Eigen::Ref<const Eigen::VectorXd>&, float*, float*, double*) const;

void BasisTable::mean_steps(double phi0, double dphi, int steps, const Eigen::Ref<const Eigen::VectorXd>& style,
                            float* mean, float* dmean, double* latent) const {
  const Eigen::Index D = values_.rows();
  if (styles_ <= kUnrolled) {
    static constexpr auto kSteps = combine_steps_table(std::make_integer_sequence<int, kUnrolled>());
    kSteps[static_cast<size_t>(styles_ - 1)](values_.data(), variance_.data(), D, nodes_, step_, phi0, dphi, steps,
                                             style.data(), mean, dmean, latent);
    return;
  }
  for (int k = 0; k < steps; ++k)
    this->mean<float>(phi0 + dphi * (k + 1), style, mean + k * D, dmean + k * D, latent + k);
}

double BasisTable::latent_at(const Cell& c, const Eigen::Ref<const Eigen::VectorXd>& style) const {
  return latent_sum(variance_.data(), styles_, c.left / styles_, c.right / styles_, c.t, style.data());
}

double BasisTable::latent_variance(double phi, const Eigen::Ref<const Eigen::VectorXd>& style) const {
  return latent_at(locate(phi), style);
}

}  // namespace phasecast
