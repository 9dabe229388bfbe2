#include "phasecast/estimator/cycle_memory.h"

#include <algorithm>
#include <cmath>
#include <limits>


namespace phasecast {

CycleMemory::CycleMemory(int channels, const CycleMemoryConfig& config)
    : cfg_(config),
      mean_(channels, config.bins),
      gain_(channels, config.bins),
      time_s_(config.bins),
      y_(channels),
      seen_(channels),
      pend_n_(channels, 2),
      pend_s_(channels, 2) {
  clear();
}

void CycleMemory::clear() {
  mean_.setZero();
  gain_.setZero();
  // "Never visited", whatever the clock: a stream's times may start anywhere, negative
  // too (a visit time of 0 made the first decay exp(+t / tau) = inf for t < 0).
  time_s_.setConstant(-std::numeric_limits<double>::infinity());
  pend_bin_[0] = pend_bin_[1] = -1;
}

void CycleMemory::clear(int channel) {
  mean_.row(channel).setZero();
  gain_.row(channel).setZero();
  pend_n_.row(channel).setZero();
  pend_s_.row(channel).setZero();
}

void CycleMemory::add(double phi, double omega, double dt_s, double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  // The two bins around phi take the frame with the linear-interpolation weights, scaled
  // by the share of a bin the phase crossed since the last frame: a bin's count is then
  // in visits (cycles), the same at 30 or 120 frames per second, slow walk or run.
  // Sums and counts are per channel, so an often-missing channel is not pulled to 0.
  // A visit goes in when the phase has left the bin's support (its two cells): a bin
  // read half-visited holds only the frames behind its centre, which pulls the next
  // forecasts back towards the current pose (a lag, worst in a new person's first cycle).
  const auto D = static_cast<int>(y.size());
  for (int d = 0; d < D; ++d) {
    const bool seen = std::isfinite(y(d));
    seen_(d) = seen ? 1.0f : 0.0f;
    y_(d) = seen ? static_cast<float>(y(d)) : 0.0f;
  }
  const int B = static_cast<int>(time_s_.size());
  const Bin c = bin_of(phi);
  const int bins[2] = {c.i, c.next};
  for (int s = 0; s < 2; ++s)
    if (pend_bin_[s] >= 0 && pend_bin_[s] != bins[0] && pend_bin_[s] != bins[1]) commit_visit(s, t_s);
  const auto visit = static_cast<float>(std::min(1.0, std::abs(omega) * dt_s * B / kTwoPi));
  const float weights[2] = {visit * (1.0f - c.frac), visit * c.frac};
  for (int k = 0; k < 2; ++k) {
    int s = pend_bin_[0] == bins[k] ? 0 : pend_bin_[1] == bins[k] ? 1 : pend_bin_[0] < 0 ? 0 : 1;
    if (pend_bin_[s] != bins[k]) {  // a free slot (the other holds the other bin)
      pend_bin_[s] = bins[k];
      pend_n_.col(s).setZero();
      pend_s_.col(s).setZero();
    }
    // Plain branch-free loops over the frame's mask and values (they vectorise), no Eigen
    // temporaries: nothing is allocated.
    float* __restrict n = pend_n_.col(s).data();
    float* __restrict sum = pend_s_.col(s).data();
    const float* __restrict seen = seen_.data();
    const float* __restrict value = y_.data();
    const float w = weights[k];
    for (int d = 0; d < D; ++d) {
      n[d] += w * seen[d];
      sum[d] += w * value[d];
    }
  }
}

void CycleMemory::commit_visit(int slot, double t_s) {
  const int b = pend_bin_[slot];
  pend_bin_[slot] = -1;
  // Both decay with the time since the bin's last visit (lazily: only visited bins).
  const auto decay = static_cast<float>(std::exp(-(t_s - time_s_(b)) / cfg_.memory_s));
  time_s_(b) = t_s;
  // Only what forecasts read is stored, g = N / (N + prior) and g T = S / (N + prior);
  // the discounted count N and sum S follow from them (g < 1 since prior > 0).
  const auto prior = static_cast<float>(cfg_.prior_cycles);
  float* __restrict g = gain_.col(b).data();
  float* __restrict gm = mean_.col(b).data();
  const float* __restrict n = pend_n_.col(slot).data();
  const float* __restrict s = pend_s_.col(slot).data();
  const auto D = static_cast<int>(gain_.rows());
  for (int d = 0; d < D; ++d) {
    const float count = prior * g[d] / (1.0f - g[d]);
    const float sum = gm[d] * (count + prior);
    const float new_count = decay * count + n[d];
    const float new_sum = decay * sum + s[d];
    g[d] = new_count / (new_count + prior);  // trust in the bin's mean grows with its visits
    gm[d] = new_sum / (new_count + prior);
  }
}

}  // namespace phasecast
