#include "phasecast/estimator/settings.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace phasecast {

namespace {
// A setting's accessor: the field of `c` at `path` (a member path of EstimatorConfig).
#define PHASECAST_SETTING(type, path, doc) \
  EstimatorSetting { #path, doc, +[](EstimatorConfig& c) -> type& { return c.path; } }
}  // namespace

std::string EstimatorSetting::value_text(const EstimatorConfig& config) const {
  EstimatorConfig copy = config;  // the accessors hand out references
  if (const auto* b = std::get_if<0>(&field)) return (*b)(copy) ? "true" : "false";
  if (const auto* i = std::get_if<1>(&field)) return std::to_string((*i)(copy));
  const double v = (*std::get_if<2>(&field))(copy);
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char text[32];
  for (int digits = 1; digits <= 17; ++digits) {  // the shortest text that reads back as v
    std::snprintf(text, sizeof text, "%.*g", digits, v);
    if (std::strtod(text, nullptr) == v) break;
  }
  return text;
}

const std::vector<EstimatorSetting>& estimator_settings() {
  static const std::vector<EstimatorSetting> all = {
      PHASECAST_SETTING(bool, adapt, "run the M-step (false: the style stays the training mean's)"),
      PHASECAST_SETTING(double, forgetting, "lambda of the on-line EM per frame at the model's rate, (0, 1]"),
      PHASECAST_SETTING(bool, em.style_prior_at_mean, "the style's ridge pulls towards the training mean (else 0)"),
      PHASECAST_SETTING(bool, em.offsets, "adapt a per-channel offset (a person's posture)"),
      PHASECAST_SETTING(double, em.offset_prior_frames, "the offsets' ridge towards 0, pseudo-frames"),
      PHASECAST_SETTING(int, em.snap_frames, "frames a channel is 90 deg off before its offset snaps"),
      PHASECAST_SETTING(bool, robust, "Cauchy weights on the normalised per-channel residuals"),
      PHASECAST_SETTING(double, robust_scale, "their scale, standard deviations"),
      PHASECAST_SETTING(double, gate_level, "a frame whose median |normalised residual| exceeds this moves nothing"),
      PHASECAST_SETTING(bool, change.enabled, "re-acquire on a sudden rise of the innovation level"),
      PHASECAST_SETTING(int, change.frames, "frames in the change detector's short-term level"),
      PHASECAST_SETTING(double, change.quantile, "the quantile over channels of |z| it watches, (0, 1)"),
      PHASECAST_SETTING(bool, clamp_omega, "keep omega within [0.5x, 2x] the training's range"),
      PHASECAST_SETTING(double, q_scale, "multiplies the model's process noise in the filter"),
      PHASECAST_SETTING(double, forecast_q_scale, "multiplies it in the forecast's spread"),
      PHASECAST_SETTING(double, r_floor_scale, "multiplies the model's R as the adapted R's floor"),
      PHASECAST_SETTING(double, r_min_deg, "no channel's noise sd below this, degrees"),
      PHASECAST_SETTING(double, r_adapt_s, "time constant of the adapted R, seconds (0: off)"),
      PHASECAST_SETTING(double, forecast_r_s, "time constant of the forecast's own noise, seconds (0: the filter's R)"),
      PHASECAST_SETTING(bool, cycle_memory.enabled, "remember the person's mean pose per phase"),
      PHASECAST_SETTING(int, cycle_memory.bins, "its phase bins, >= 4"),
      PHASECAST_SETTING(double, cycle_memory.memory_s, "its time constant, seconds"),
      PHASECAST_SETTING(double, cycle_memory.prior_cycles, "a bin seen in N cycles pulls N / (N + this) of the way"),
      PHASECAST_SETTING(double, unseen_shrink, "the first cycle's move taken back by its signal-to-noise, [0, 1]"),
      PHASECAST_SETTING(bool, carry.enabled, "carry the latest residual into the forecast"),
      PHASECAST_SETTING(double, carry.horizon_s, "the lags it learns reach this far, seconds"),
      PHASECAST_SETTING(double, max_gap_s, "a longer gap between frames restarts the track, seconds"),
      PHASECAST_SETTING(double, warmup_s, "status `warming` this long after a (re)start, seconds"),
      PHASECAST_SETTING(int, history_frames, "recent frames a lost lock is re-acquired on"),
      PHASECAST_SETTING(double, speed_check_s, "the past a re-acquired lock must explain better, seconds"),
      PHASECAST_SETTING(bool, relock, "re-acquire when omega leaves the training's range"),
      PHASECAST_SETTING(bool, hold.enabled, "forecast a person who stops as standing still"),
      PHASECAST_SETTING(double, hold.memory_s, "time constant of the hold's scores, seconds"),
      PHASECAST_SETTING(int, stability.reinits, "re-initialisations within 2 s that make the status `lost`"),
  };
  return all;
}

const EstimatorSetting* find_estimator_setting(const std::string& name) {
  for (const auto& s : estimator_settings())
    if (name == s.name) return &s;
  return nullptr;
}

}  // namespace phasecast
