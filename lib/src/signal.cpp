#include "phasecast/signal.h"

#include <cmath>
#include <numeric>

#include "phasecast/error.h"

namespace phasecast {

Eigen::MatrixXd resample(const Eigen::MatrixXd& frames, double rate_in_hz, double rate_out_hz) {
  if (!(rate_in_hz > 0) || !(rate_out_hz > 0))
    throw Error("resample: rates must be positive (got " + std::to_string(rate_in_hz) + " -> " +
                std::to_string(rate_out_hz) + " Hz)");
  const Eigen::Index T = frames.rows();
  if (T == 0) return frames;
  const double ratio = rate_in_hz / rate_out_hz;  // input frames per output frame
  // Small tolerance so that an exact ratio keeps the last frame despite rounding.
  const auto n_out = static_cast<Eigen::Index>(std::floor((T - 1) / ratio + 1e-9)) + 1;
  Eigen::MatrixXd out(n_out, frames.cols());
  for (Eigen::Index k = 0; k < n_out; ++k) {
    const double pos = k * ratio;
    const auto i0 = std::min<Eigen::Index>(static_cast<Eigen::Index>(std::floor(pos + 1e-9)), T - 1);
    const double a = std::max(0.0, pos - static_cast<double>(i0));
    if (i0 + 1 >= T || a < 1e-12) out.row(k) = frames.row(i0);
    else out.row(k) = (1.0 - a) * frames.row(i0) + a * frames.row(i0 + 1);
  }
  return out;
}

int DeglitchReport::total() const {
  return std::accumulate(wraps.begin(), wraps.end(), 0) + std::accumulate(jumps.begin(), jumps.end(), 0);
}

DeglitchReport unwrap_and_deglitch(Eigen::MatrixXd& frames, double max_jump_deg) {
  DeglitchReport report;
  const Eigen::Index T = frames.rows(), D = frames.cols();
  report.wraps.assign(static_cast<size_t>(D), 0);
  report.jumps.assign(static_cast<size_t>(D), 0);
  for (Eigen::Index d = 0; d < D; ++d) {
    double correction = 0.0;  // added to every raw sample from here on
    double prev_raw = T > 0 ? frames(0, d) : 0.0;
    double prev_step = 0.0;  // last accepted frame-to-frame change
    for (Eigen::Index t = 1; t < T; ++t) {
      const double raw = frames(t, d);
      double step = raw - prev_raw;
      prev_raw = raw;
      const double wraps = std::round(step / 360.0);
      if (wraps != 0.0 && std::abs(step - 360.0 * wraps) <= max_jump_deg) {
        correction -= 360.0 * wraps;
        step -= 360.0 * wraps;
        report.wraps[static_cast<size_t>(d)] += static_cast<int>(std::abs(wraps));
      } else if (std::abs(step) > max_jump_deg) {
        // An Euler flip or a glitch: replace the jump by the previous change, so the
        // motion continues smoothly.
        correction -= step - prev_step;
        step = prev_step;
        ++report.jumps[static_cast<size_t>(d)];
      }
      prev_step = step;
      frames(t, d) = raw + correction;
    }
    if (T > 0) {
      const double mean = frames.col(d).mean();
      const double turns = std::ceil((mean - 180.0) / 360.0);  // mean - 360 turns in (-180, 180]
      if (turns != 0.0) frames.col(d).array() -= 360.0 * turns;
    }
  }
  return report;
}

}  // namespace phasecast
