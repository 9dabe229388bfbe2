// Acquisition (beyond the paper): where the phase and speed start, and where they start
// again when the lock is lost. The EKF is a single Gaussian and walking is nearly
// symmetric, so a wrong start converges to the wrong half-cycle: a grid search scores a
// phase grid against the frame, or a phase x speed grid against the recent frames.
#include <algorithm>
#include <cmath>
#include <limits>

#include "../robust_cost.h"
#include "phasecast/constants.h"
#include "phasecast/estimator.h"

namespace phasecast {

double Estimator::robust_cost(double phi, const Eigen::Ref<const Eigen::VectorXd>& y) {
  table_->mean(phi, em_.style(), mu_, dmu_);
  return phasecast::robust_cost(y, mu_, em_.offset(), r_eff_, cfg_.robust, cfg_.robust_scale * cfg_.robust_scale);
}

double Estimator::track_cost(double t_s, double phi, double omega, int frames, bool as_run) {
  double cost = 0.0;
  for (int back = 1; back <= frames; ++back) {  // the most recent frames
    const double then_s = history_.time_s(back), ran_phi = history_.phase(back);
    const bool ran = as_run && std::isfinite(ran_phi) && then_s >= t_init_;
    cost += robust_cost(ran ? ran_phi : phi - omega * (t_s - then_s), history_.frame(back));
  }
  return cost;
}

double Estimator::grid_search(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent, double& best_phi,
                              double& best_omega) {
  const double omega_lo = model_->omega_min, omega_hi = model_->omega_max;  // the training's speeds
  const int P = kInitPhases;
  const int frames = std::min(recent, history_.size());
  const int S = frames >= 3 ? kInitSpeeds : 1;  // fewer frames cannot tell the speed
  double best = std::numeric_limits<double>::infinity();
  best_phi = 0.0;
  best_omega = omega_mean_;
  for (int si = 0; si < S; ++si) {
    const double omega = S == 1 ? omega_mean_ : omega_lo + (omega_hi - omega_lo) * si / (S - 1);
    for (int pi = 0; pi < P; ++pi) {
      const double phi = kTwoPi * pi / P;
      const double cost = S == 1 ? robust_cost(phi, y) : track_cost(t_s, phi, omega, frames);
      if (cost < best) {
        best = cost;
        best_phi = phi;
        best_omega = omega;
      }
    }
  }
  return best;
}

void Estimator::initialise(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent) {
  double phi = 0.0, omega = 0.0;
  grid_search(t_s, y, recent, phi, omega);
  start_track(t_s, phi, omega);
}

void Estimator::start_track(double t_s, double phi, double omega) {
  const double sd_omega = omega_spread_;
  const double sd_phi = 2.0 * kTwoPi / kInitPhases;  // two cells of the grid
  ekf_.reset(omega, phi, Eigen::Vector2d(sd_omega * sd_omega, sd_phi * sd_phi).asDiagonal());
  initialised_ = true;
  t_init_ = t_s;
  if (history_.size() > 0 && history_.time_s(1) == t_s) history_.set_latest_phase(phi);  // this frame is the new track's
  carry_.restart();  // residuals from before are not this track's
  memory_.clear();
  change_.restart();
  rejected_run_ = 0;
  speed_kept_t_ = -std::numeric_limits<double>::infinity();
}

bool Estimator::relock(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  const bool implausible =
      (ekf_.omega() < kRelockLow * model_->omega_min || ekf_.omega() > kRelockHigh * model_->omega_max) &&
      !(t_s - speed_kept_t_ < cfg_.speed_check_s);
  implausible_run_ = implausible ? implausible_run_ + 1 : 0;
  if (implausible_run_ < kImplausibleFrames || history_.size() < cfg_.history_frames) return false;
  implausible_run_ = 0;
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
  double phi = 0.0, omega = 0.0;
  grid_search(t_s, y, cfg_.history_frames, phi, omega);
  auto better = [&](int frames) {  // the re-acquired lock explains the latest frames better
    return track_cost(t_s, phi, omega, frames) < track_cost(t_s, ekf_.phase(), ekf_.omega(), frames, true);
  };
  const int check = history_.frames_within(t_s, cfg_.speed_check_s);
  // A shorter past (a track's first 0.6 s) cannot vouch for an odd speed. Nor can a pose
  // held still (the hold fallback forecasts it) or the start of walking again: the past
  // that vouches must have been moving throughout. Until then the track is re-acquired
  // as before (`lost` while that keeps failing).
  const bool vouched =
      (check < history_.size() || t_s - t_init_ >= cfg_.speed_check_s) && t_s - hold_.still_since_s() >= cfg_.speed_check_s;
  if (vouched && !better(cfg_.history_frames) && !better(check)) {
    speed_kept_t_ = t_s;  // this person's speed; looked at again after speed_check_s
    return false;
  }
  // Relocks that keep failing on a track that had been going (a person who stood still
  // and walks on): the style and offsets learned meanwhile are the stand's, so start
  // them afresh, as a detected change does. Not in a stream's first seconds, where a few
  // relocks are the normal search and what was learned helps.
  if (stability_.unstable(t_) && t_s - t_start_ > LockStability::kWindowS) forget_the_person();
  start_track(t_s, phi, omega);
  stability_.note(t_s);
  return true;
}

}  // namespace phasecast
