/// @file
/// Period and phase of a periodic trial, and its mean cycle on a phase grid
/// (paper eq. 3-5; docs/algorithm.md, sections 2 and 4).
#pragma once

#include <Eigen/Core>

namespace phasecast {

struct PeriodOptions {
  double min_period_s = 0.3;      ///< shortest full cycle searched, seconds
  double max_period_s = 2.5;      ///< longest full cycle searched, seconds
  double max_lag_fraction = 0.75; ///< lags are at most this fraction of the trial
  double first_peak_ratio = 0.8;  ///< take the first local maximum within this ratio of the best
  double min_channel_std_deg = 0.5;  ///< channels flatter than this are left out
  double min_score = 0.35;        ///< below this pooled correlation at the period: not periodic
};

struct PeriodEstimate {
  double period_frames = 0.0;  ///< full cycle, frames (sub-frame precision)
  double mean_correlation = 0.0;  ///< channel-averaged correlation at the peak, in [-1, 1]
  double score = 0.0;  ///< variance-weighted (pooled) correlation at the peak, in [-1, 1]
  bool periodic = false;       ///< a peak was found and score >= min_score
  const char* reason = "";     ///< why not periodic, for reports
};

/// Estimate the full gait cycle of T x D frames at `rate_hz` (eq. 3, made robust):
/// the mean-removed, overlap-normalised autocorrelation of each non-constant channel,
/// averaged over channels; the first local maximum within `first_peak_ratio` of the
/// best one in the lag range; a parabolic fit through the peak for sub-frame precision.
/// The trial is called periodic when the variance-weighted correlation of all
/// non-constant channels at that lag reaches `min_score` (a walk: 0.5-0.98 on the CMU
/// trials; a kick 0.16, a cartwheel -0.44).
PeriodEstimate estimate_period(const Eigen::MatrixXd& frames, double rate_hz,
                               const PeriodOptions& options = {});

/// The mean cycle of T x D frames on `phases` equally spaced phases: row c is the
/// average over all whole cycles k of the frames at time
/// `start_frame + (k + c / phases) * period_frames` (linear interpolation).
/// Requires at least one whole cycle after `start_frame`. Returns phases x D.
Eigen::MatrixXd mean_cycle(const Eigen::MatrixXd& frames, double period_frames, int phases,
                           double start_frame = 0.0);

/// Sample a periodic cycle (rows = equally spaced phases of one period) at
/// `phases` phases starting at `shift` cycles (fraction of a period, any sign),
/// with periodic linear interpolation. Returns phases x D.
Eigen::MatrixXd resample_cycle(const Eigen::MatrixXd& cycle, int phases, double shift = 0.0);

/// The shift s (fraction of a cycle, in [0, 1)) that best aligns `cycle` to
/// `reference` (both N x D on the same phase grid): maximises the circular
/// cross-correlation sum_c <cycle(c + s), reference(c)> of the mean-removed
/// channels (eq. 4), with a parabolic refinement of the best grid shift.
double circular_alignment(const Eigen::MatrixXd& cycle, const Eigen::MatrixXd& reference);

}  // namespace phasecast
