#include "phasecast/alignment.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "phasecast/error.h"

namespace phasecast {

namespace {

/// Vertex of the parabola through (-1, ym), (0, y0), (1, yp), as an offset in [-0.5, 0.5].
double parabolic_offset(double ym, double y0, double yp) {
  const double denom = ym - 2.0 * y0 + yp;
  if (!(denom < 0.0)) return 0.0;  // not a maximum
  return std::clamp(0.5 * (ym - yp) / denom, -0.5, 0.5);
}

/// The channels whose standard deviation reaches min_std_deg: the others cannot show a period.
std::vector<Eigen::Index> moving_channels(const Eigen::MatrixXd& frames, double min_std_deg) {
  std::vector<Eigen::Index> channels;
  for (Eigen::Index d = 0; d < frames.cols(); ++d) {
    const double mean = frames.col(d).mean();
    const double sd = std::sqrt((frames.col(d).array() - mean).square().mean());
    if (sd >= min_std_deg) channels.push_back(d);
  }
  return channels;
}

/// r(j): the mean over the channels of the Pearson correlation between x[0, T-j) and x[j, T).
double lag_correlation(const Eigen::MatrixXd& frames, const std::vector<Eigen::Index>& channels, int j) {
  const Eigen::Index T = frames.rows();
  double sum = 0.0;
  int used = 0;
  for (Eigen::Index d : channels) {
    const auto a = frames.col(d).head(T - j).array();
    const auto b = frames.col(d).tail(T - j).array();
    const double ma = a.mean(), mb = b.mean();
    const double saa = (a - ma).square().sum(), sbb = (b - mb).square().sum();
    if (saa <= 0.0 || sbb <= 0.0) continue;
    sum += ((a - ma) * (b - mb)).sum() / std::sqrt(saa * sbb);
    ++used;
  }
  return used ? sum / used : 0.0;
}

/// The variance-weighted (pooled) correlation at lag j: large, rhythmic channels (legs,
/// arms) dominate it, while the plain channel average is pulled down by small channels
/// that barely move periodically (fingers, head) even in a clean walk.
double pooled_correlation(const Eigen::MatrixXd& frames, const std::vector<Eigen::Index>& channels, int j) {
  const Eigen::Index T = frames.rows();
  double num = 0.0, den = 0.0;
  for (Eigen::Index d : channels) {
    const auto a = frames.col(d).head(T - j).array();
    const auto b = frames.col(d).tail(T - j).array();
    const double ma = a.mean(), mb = b.mean();
    num += ((a - ma) * (b - mb)).sum();
    den += std::sqrt((a - ma).square().sum() * (b - mb).square().sum());
  }
  return den > 0.0 ? num / den : 0.0;
}

/// The first local maximum of r in [min_lag, max_lag] that reaches first_peak_ratio times
/// the highest one (the fundamental, not a multiple of it); -1 if r has none there.
int first_strong_peak(const std::vector<double>& r, int min_lag, int max_lag, double first_peak_ratio) {
  double best = -2.0;
  std::vector<int> peaks;
  for (int j = min_lag; j <= max_lag; ++j) {
    const double v = r[static_cast<size_t>(j)];
    if (v >= r[static_cast<size_t>(j - 1)] && v > r[static_cast<size_t>(j + 1)]) {
      peaks.push_back(j);
      best = std::max(best, v);
    }
  }
  if (peaks.empty()) return -1;
  for (int j : peaks)
    if (r[static_cast<size_t>(j)] >= first_peak_ratio * best) return j;
  return peaks.front();
}

}  // namespace

PeriodEstimate estimate_period(const Eigen::MatrixXd& frames, double rate_hz,
                               const PeriodOptions& options) {
  PeriodEstimate est;
  const Eigen::Index T = frames.rows();
  const int min_lag = std::max(2, static_cast<int>(std::ceil(options.min_period_s * rate_hz)));
  const int max_lag = std::min(static_cast<int>(std::floor(options.max_period_s * rate_hz)),
                               static_cast<int>(std::floor(options.max_lag_fraction * T)));
  if (max_lag < min_lag + 2) {
    est.reason = "trial too short for the period search";
    return est;
  }
  const std::vector<Eigen::Index> channels = moving_channels(frames, options.min_channel_std_deg);
  if (channels.empty()) {
    est.reason = "every channel is constant";
    return est;
  }
  std::vector<double> r(static_cast<size_t>(max_lag + 2), 0.0);
  for (int j = min_lag - 1; j <= max_lag + 1 && j < T - 1; ++j) r[static_cast<size_t>(j)] = lag_correlation(frames, channels, j);
  const int chosen = first_strong_peak(r, min_lag, max_lag, options.first_peak_ratio);
  if (chosen < 0) {
    est.reason = "no autocorrelation peak in the period range";
    return est;
  }
  const auto c = static_cast<size_t>(chosen);
  est.period_frames = chosen + parabolic_offset(r[c - 1], r[c], r[c + 1]);
  est.mean_correlation = r[c];
  // Periodicity is judged on the pooled correlation at the chosen lag.
  est.score = pooled_correlation(frames, channels, chosen);
  est.periodic = est.score >= options.min_score;
  if (!est.periodic) est.reason = "autocorrelation peak too weak (not periodic)";
  return est;
}

Eigen::MatrixXd mean_cycle(const Eigen::MatrixXd& frames, double period_frames, int phases,
                           double start_frame) {
  const Eigen::Index T = frames.rows();
  if (!(period_frames > 1.0) || phases < 2)
    throw Error("mean_cycle: need period > 1 frame and at least 2 phases (period " +
                std::to_string(period_frames) + ", phases " + std::to_string(phases) + ")");
  const int cycles = static_cast<int>(std::floor((T - 1 - start_frame) / period_frames + 1e-9));
  if (cycles < 1 || start_frame < 0)
    throw Error("mean_cycle: " + std::to_string(T) + " frames hold no whole cycle of " +
                std::to_string(period_frames) + " frames after frame " + std::to_string(start_frame));
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(phases, frames.cols());
  for (int k = 0; k < cycles; ++k)
    for (int c = 0; c < phases; ++c) {
      const double pos = start_frame + (k + static_cast<double>(c) / phases) * period_frames;
      const auto i0 = std::min<Eigen::Index>(static_cast<Eigen::Index>(pos), T - 2);
      const double a = pos - static_cast<double>(i0);
      out.row(c) += (1.0 - a) * frames.row(i0) + a * frames.row(i0 + 1);
    }
  return out / cycles;
}

Eigen::MatrixXd resample_cycle(const Eigen::MatrixXd& cycle, int phases, double shift) {
  const Eigen::Index N = cycle.rows();
  Eigen::MatrixXd out(phases, cycle.cols());
  for (int c = 0; c < phases; ++c) {
    double u = (static_cast<double>(c) / phases + shift) * N;
    u -= std::floor(u / N) * N;  // [0, N)
    const auto i0 = std::min<Eigen::Index>(static_cast<Eigen::Index>(u), N - 1);
    const double a = u - static_cast<double>(i0);
    out.row(c) = (1.0 - a) * cycle.row(i0) + a * cycle.row((i0 + 1) % N);
  }
  return out;
}

double circular_alignment(const Eigen::MatrixXd& cycle, const Eigen::MatrixXd& reference) {
  if (cycle.rows() != reference.rows() || cycle.cols() != reference.cols())
    throw Error("circular_alignment: cycles differ in shape");
  const Eigen::Index N = cycle.rows();
  const Eigen::RowVectorXd ma = cycle.colwise().mean(), mb = reference.colwise().mean();
  const Eigen::MatrixXd a = cycle.rowwise() - ma, b = reference.rowwise() - mb;
  // score(s) = sum_c a(c + s) . b(c): the wrapped diagonals of a b^T (one matrix product
  // instead of N strided row sweeps: N = 512 phases x 60 channels takes 1 ms, not 40).
  const Eigen::MatrixXd products = a * b.transpose();  // (i, c) = a(i) . b(c)
  std::vector<double> score(static_cast<size_t>(N), 0.0);
  for (Eigen::Index c = 0; c < N; ++c)
    for (Eigen::Index s = 0; s < N; ++s) score[static_cast<size_t>(s)] += products((c + s) % N, c);
  Eigen::Index best = 0;
  for (Eigen::Index s = 1; s < N; ++s)
    if (score[static_cast<size_t>(s)] > score[static_cast<size_t>(best)]) best = s;
  const double off = parabolic_offset(score[static_cast<size_t>((best + N - 1) % N)],
                                      score[static_cast<size_t>(best)],
                                      score[static_cast<size_t>((best + 1) % N)]);
  double shift = (static_cast<double>(best) + off) / N;
  shift -= std::floor(shift);
  return shift;
}

}  // namespace phasecast
