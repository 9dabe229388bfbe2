/// @file
/// The cycle memory (beyond the paper): the stream's own mean pose per phase bin, which
/// the forecast moves towards as the bins fill.
///
/// A new person's shape differs from every style combination in ways that repeat every
/// cycle. The memory keeps the person's mean pose T(phi) per phase bin (a discounted sum
/// S of frames over a discounted count N of visits, decayed lazily per bin) and moves a
/// pose p from the model towards it: p + g (T - p), g = N / (N + prior). Only g and g T
/// are stored (N and S follow). It is kept in pose space, not as a residual, so it does
/// not go stale while the style and offsets move; it reads the filter's phase and never
/// feeds back into it, so it cannot trade off against the phase or the style (a
/// per-stream shape term inside the filter did, and lost).
#pragma once

#include <Eigen/Core>
#include <algorithm>

#include "phasecast/constants.h"
#include "phasecast/filter.h"

namespace phasecast {

struct CycleMemoryConfig {
  bool enabled = true;            ///< learn the person's mean pose per phase and pull forecasts towards it
  int bins = 16;                  ///< phase bins (linear interpolation between them), >= 4
  double memory_s = 3.0;          ///< time constant of a bin's statistics, s (a few cycles of one person)
  double prior_cycles = 0.25;     ///< a bin seen in N cycles pulls N / (N + this) of the way to its mean
};

/// Pose p (degrees) pulled towards the memory between two bins: p + g (T - p), with g T
/// and g linear from bin 0 (gm0, g0) to bin 1 (gm1, g1) at frac. By value, so that the
/// kernels that call it on restrict-qualified rows still vectorise.
[[gnu::always_inline]] inline float pulled(float p, float gm0, float gm1, float g0, float g1, float frac) {
  const float gm = gm0 + frac * (gm1 - gm0);
  const float g = g0 + frac * (g1 - g0);
  return p + (gm - g * p);
}

/// The memory around one phase: the two bins either side and the position between them.
struct CycleCell {
  const float *gm0, *gm1;  ///< g T of the two bins (D each, degrees)
  const float *g0, *g1;    ///< g of the two bins (D each)
  float frac;              ///< position from bin 0 to bin 1, [0, 1)
  /// Pose p of channel d (the model's, degrees) pulled towards the remembered one.
  float pull(int d, float p) const { return pulled(p, gm0[d], gm1[d], g0[d], g1[d], frac); }
  /// The memory's trust in this phase for channel d: g, in [0, 1).
  float trust(int d) const { return g0[d] + frac * (g1[d] - g0[d]); }
};

class CycleMemory {
 public:
  CycleMemory(int channels, const CycleMemoryConfig& config);

  /// Forget every bin (a new track: what the memory held is another track's).
  void clear();
  /// Forget one channel (it jumped: what it did before is no guide).
  void clear(int channel);
  /// Add the frame y (D, degrees; channels not finite are skipped) at phase phi (rad),
  /// of a track at omega (rad/s), dt_s after the last frame, at time t_s.
  void add(double phi, double omega, double dt_s, double t_s, const Eigen::Ref<const Eigen::VectorXd>& y);
  /// The memory around phase phi (rad, any value). All zero while nothing is in: no pull.
  /// Inline: every forecast step reads one.
  CycleCell cell(double phi) const {
    const Bin c = bin_of(phi);
    return {mean_.col(c.i).data(), mean_.col(c.next).data(), gain_.col(c.i).data(), gain_.col(c.next).data(), c.frac};
  }

 private:
  struct Bin {
    int i, next;  // the bins either side of a phase, next = i + 1 mod B
    float frac;   // from i to next, [0, 1)
  };
  Bin bin_of(double phi) const {
    const int B = static_cast<int>(time_s_.size());
    const double x = wrap_phase(phi) * (B / kTwoPi);
    const int i = std::min(static_cast<int>(x), B - 1);
    return {i, i + 1 == B ? 0 : i + 1, static_cast<float>(x - i)};
  }
  void commit_visit(int slot, double t_s);  // add a finished visit to its bin

  CycleMemoryConfig cfg_;
  Eigen::MatrixXf mean_;               // D x B: g T = S / (N + prior), degrees
  Eigen::MatrixXf gain_;               // D x B: g = N / (N + prior)
  Eigen::VectorXd time_s_;             // B: time of the bin's last visit
  Eigen::VectorXf y_, seen_;           // D: the frame (0 where missing) and its mask, work space
  Eigen::MatrixXf pend_n_, pend_s_;    // D x 2: the visit in progress of two bins (count, sum)
  int pend_bin_[2] = {-1, -1};         // their bins (-1: slot free)
};

}  // namespace phasecast
