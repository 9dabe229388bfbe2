/// @file
/// Acquisition (beyond the paper): where the phase and speed start, and where they start
/// again when the lock is lost. The EKF is a single Gaussian and walking is nearly
/// symmetric, so a wrong start converges to the wrong half-cycle: a grid search scores a
/// phase grid against the frame, or a phase x speed grid against the recent frames
/// (docs/algorithm.md, section 4).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <memory>
#include <optional>

#include "phasecast/basis.h"
#include "phasecast/estimator/frame_history.h"
#include "phasecast/model.h"

namespace phasecast {

struct AcquisitionConfig {
  double robust_scale_sd = 3.0;  ///< Cauchy scale of the search's cost, standard deviations; 0: squared cost
  int history_frames = 12;       ///< recent frames a lost lock is re-acquired on
  double speed_check_s = 0.6;    ///< the past a re-acquired lock must explain better than the track, seconds
};

/// A phase and speed to start a track at.
struct Lock {
  double phase_rad = 0.0;
  double omega_rad_s = 0.0;
};

/// The pose model the search scores frames against: M(phase) w + b with noise R (D each).
struct SearchModel {
  const Eigen::VectorXd& style;
  const Eigen::VectorXd& offset_deg;
  const Eigen::VectorXd& r_deg2;
};

/// The running track, as the lost-lock check sees it.
struct TrackNow {
  double phase_rad, omega_rad_s;
  double started_s;     ///< the track's (re)initialisation
  double still_since_s; ///< since when the pose has been held still (HoldFallback::still_since_s)
};

class Acquisition {
 public:
  static constexpr int kInitPhases = 128;     ///< phase grid of the (re)initialisation: 2.8 deg of phase
  static constexpr int kInitSpeeds = 7;       ///< speed grid of a re-initialisation on recent frames
  static constexpr double kRelockLow = 0.75;  ///< a speed below this times the training's slowest has lost lock...
  static constexpr double kRelockHigh = 1.33; ///< ...and one above this times its fastest
  static constexpr int kImplausibleFrames = 3;  ///< frames at such a speed before the lock is re-acquired

  Acquisition(std::shared_ptr<const Model> model, std::shared_ptr<const BasisTable> table,
              const AcquisitionConfig& config);

  /// Forget the lost-lock check's state.
  void reset();
  /// A new track: an odd speed it runs at must be vouched for afresh.
  void restart() { speed_kept_s_ = -std::numeric_limits<double>::infinity(); }

  /// The initial speed (the training trials' mean omega) and its prior sd (their spread,
  /// at least 0.1 rad/s), rad/s.
  double omega_mean() const { return omega_mean_; }
  double omega_spread() const { return omega_spread_; }
  /// The phase's prior sd at a start: two cells of the phase grid, rad.
  static double phase_spread();

  /// The best lock on the `recent` latest frames of `history` (a phase x speed grid over
  /// the training's speeds, from three frames on), or on y alone at the mean speed.
  Lock search(const FrameHistory& history, const SearchModel& pose, double t_s, const Eigen::Ref<const Eigen::VectorXd>& y,
              int recent);
  /// The lost-lock check after a frame's update at t_s, with the filter's speed omega:
  /// true once the speed has been implausible (outside [kRelockLow min, kRelockHigh max]
  /// of training, and not vouched for within speed_check_s) for kImplausibleFrames frames
  /// and the history holds history_frames frames to re-acquire on; relock() is due then.
  bool lock_lost(double t_s, double omega_rad_s, int history_frames) {
    const bool implausible = (omega_rad_s < kRelockLow * model_->omega_min ||
                              omega_rad_s > kRelockHigh * model_->omega_max) &&
                             !(t_s - speed_kept_s_ < cfg_.speed_check_s);
    implausible_run_ = implausible ? implausible_run_ + 1 : 0;
    if (implausible_run_ < kImplausibleFrames || history_frames < cfg_.history_frames) return false;
    implausible_run_ = 0;
    return true;
  }
  /// After lock_lost(): a lock to re-acquire at, or none when the running track explains
  /// the past better than any lock (an odd speed that is real).
  std::optional<Lock> relock(const FrameHistory& history, const SearchModel& pose, double t_s,
                             const Eigen::Ref<const Eigen::VectorXd>& y, const TrackNow& track);

 private:
  double frame_cost(const SearchModel& pose, double phi, const Eigen::Ref<const Eigen::VectorXd>& y);
  /// Robust cost of the track (phase phi at t_s, speed omega) on the `frames` latest
  /// frames; `since_s`: at the phases the filter had after each frame from since_s on.
  double track_cost(const FrameHistory& history, const SearchModel& pose, double t_s, const Lock& lock, int frames,
                    double since_s = std::numeric_limits<double>::infinity());

  std::shared_ptr<const Model> model_;
  std::shared_ptr<const BasisTable> table_;
  AcquisitionConfig cfg_;
  double omega_mean_ = 0.0, omega_spread_ = 0.0;
  int implausible_run_ = 0;  // consecutive frames with omega outside the training range
  double speed_kept_s_ = 0.0;  // when a lost-lock check last kept the track's odd speed
  Eigen::VectorXd mu_, dmu_;  // work space: the model's pose at a candidate phase
};

}  // namespace phasecast
