// Acquisition (beyond the paper): where the phase and speed start, and where they start
// again when the lock is lost.
#include "phasecast/estimator/acquisition.h"

#include <algorithm>
#include <cmath>

#include "../robust_cost.h"
#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

Acquisition::Acquisition(std::shared_ptr<const Model> model, std::shared_ptr<const BasisTable> table,
                         const AcquisitionConfig& config)
    : model_(std::move(model)), table_(std::move(table)), cfg_(config) {
  if (!model_ || !table_) throw Error("Acquisition: model and basis table are required");
  const auto& training = model_->training;
  const auto trials = static_cast<double>(training.size());
  for (const auto& t : training) omega_mean_ += kTwoPi / t.period_s;
  omega_mean_ = training.empty() ? 0.5 * (model_->omega_min + model_->omega_max) : omega_mean_ / trials;
  for (const auto& t : training) omega_spread_ += std::pow(kTwoPi / t.period_s - omega_mean_, 2);
  omega_spread_ = training.size() > 1 ? std::sqrt(omega_spread_ / (trials - 1.0))
                                      : 0.25 * (model_->omega_max - model_->omega_min);
  omega_spread_ = std::max(omega_spread_, 0.1);
  mu_.resize(model_->channel_count());
  dmu_.resize(model_->channel_count());
  reset();
}

void Acquisition::reset() {
  implausible_run_ = 0;
  restart();
}

double Acquisition::phase_spread() { return 2.0 * kTwoPi / kInitPhases; }

double Acquisition::frame_cost(const SearchModel& pose, double phi, const Eigen::Ref<const Eigen::VectorXd>& y) {
  table_->mean(phi, pose.style, mu_, dmu_);
  const double c = cfg_.robust_scale_sd;
  return robust_cost(y, mu_, pose.offset_deg, pose.r_deg2, c > 0.0, c * c);
}

double Acquisition::track_cost(const FrameHistory& history, const SearchModel& pose, double t_s, const Lock& lock,
                               int frames, double since_s) {
  double cost = 0.0;
  for (int back = 1; back <= frames; ++back) {  // the most recent frames
    const double then_s = history.time_s(back), ran_phi = history.phase(back);
    const bool ran = std::isfinite(ran_phi) && then_s >= since_s;
    cost += frame_cost(pose, ran ? ran_phi : lock.phase_rad - lock.omega_rad_s * (t_s - then_s), history.frame(back));
  }
  return cost;
}

Lock Acquisition::search(const FrameHistory& history, const SearchModel& pose, double t_s,
                         const Eigen::Ref<const Eigen::VectorXd>& y, int recent) {
  const double omega_lo = model_->omega_min, omega_hi = model_->omega_max;  // the training's speeds
  const int P = kInitPhases;
  const int frames = std::min(recent, history.size());
  const int S = frames >= 3 ? kInitSpeeds : 1;  // fewer frames cannot tell the speed
  double best = std::numeric_limits<double>::infinity();
  Lock lock{0.0, omega_mean_};
  for (int si = 0; si < S; ++si) {
    const double omega = S == 1 ? omega_mean_ : omega_lo + (omega_hi - omega_lo) * si / (S - 1);
    for (int pi = 0; pi < P; ++pi) {
      const Lock candidate{kTwoPi * pi / P, omega};
      const double cost = S == 1 ? frame_cost(pose, candidate.phase_rad, y)
                                 : track_cost(history, pose, t_s, candidate, frames);
      if (cost < best) {
        best = cost;
        lock = candidate;
      }
    }
  }
  return lock;
}

std::optional<Lock> Acquisition::relock(const FrameHistory& history, const SearchModel& pose, double t_s,
                                        const Eigen::Ref<const Eigen::VectorXd>& y, const TrackNow& track) {
  // Re-acquire on the training's speeds (0.2 s of frames cannot tell a walk from one at
  // half its speed), unless the track explains the frames better: a person slower or
  // faster than anyone in training is real, and re-acquiring them at the training's
  // slowest, from where the filter drifted back down and relocked again, went on for
  // ever (12_01 at 0.6x its speed: 42 relocks in 7 s). The track is kept only if it is
  // better both on the search's frames (a person who stood and walks on: the stand's
  // track fits the stand) and over speed_check_s (over 0.2 s a track whose speed a
  // plateau of poses has dragged towards 0 fits as well). The track is scored at the
  // phases the filter had, frame by frame, not on a line of its current speed: a
  // person's speed varies within the cycle, and the line lost to a fresh candidate once
  // a cycle (12_01 at 0.6x, with the filter's Q halved: 6 re-initialisations, 5.26 deg;
  // scored as run: 4, 3.96).
  const Lock found = search(history, pose, t_s, y, cfg_.history_frames);
  const Lock running{track.phase_rad, track.omega_rad_s};
  auto better = [&](int frames) {  // the re-acquired lock explains the latest frames better
    return track_cost(history, pose, t_s, found, frames) <
           track_cost(history, pose, t_s, running, frames, track.started_s);
  };
  const int check = history.frames_within(t_s, cfg_.speed_check_s);
  // A shorter past (a track's first 0.6 s) cannot vouch for an odd speed. Nor can a pose
  // held still (the hold fallback forecasts it) or the start of walking again: the past
  // that vouches must have been moving throughout. Until then the track is re-acquired
  // as before (`lost` while that keeps failing).
  const bool vouched = (check < history.size() || t_s - track.started_s >= cfg_.speed_check_s) &&
                       t_s - track.still_since_s >= cfg_.speed_check_s;
  if (vouched && !better(cfg_.history_frames) && !better(check)) {
    speed_kept_s_ = t_s;  // this person's speed; looked at again after speed_check_s
    return std::nullopt;
  }
  return found;
}

}  // namespace phasecast
