/// @file
/// The person's own root motion, on line (beyond the paper). A frame may carry the body
/// root's world pose (root_motion.h). The person's means come from their poses over the
/// last cycle; the model's root motion r(phi, omega) (root_model.h) says how the channels
/// swing about their means within the cycle. The forecast integrates both from the last
/// pose:
///
///   (1) history    the latest poses (RootTracker::kHistory): time, position, heading psi
///                  (unwrapped); afresh after a gap (max_gap_s) or a jump (a body root faster
///                  than max_speed_m_s: another take, a capture re-calibrated)
///   (2) cycle      W = min(P, the history's span), P = 2 pi / omega: the mean floor
///                  velocity on the forward and lateral axes of the mean heading
///                  (psi_t + psi_{t-W}) / 2, V_l = lateral(x_t - x_{t-W}) / W - S_l / W over
///                  the last W seconds, and V_f = forward(x_t - x_{t-w}) / w - S_f / w over
///                  the last step, w = min(P / 2, W): the speed swings twice a cycle (a step
///                  each), the sway once, and a step's mean lags an accelerating person by
///                  P / 4, not P / 2. S is the integral of the model's swing beta g . s (4,
///                  6, 7) over the window: over whole swings it is 0, over part of one (a
///                  stream's first second) it takes the swing out of the means. The turn
///                  rate  Omega = angle(d_t, d_{t-P/2}) / (P/2), d_t = floor(x_t - x_{t-P})
///                  the chord of the cycle to t: 0 until 1.5 cycles are seen, and below
///                  0.3 m/s (turning on the spot) the heading's (psi_t - psi_{t-P}) / P
///   (3) means      of height, pitch and roll less the model's swing,
///                  m <- m + max(a, 1/n) (c_t - s(phi_t, omega_t) - m),  a = min(1, dt / tau),
///                  s = r - rbar(omega) the swing, rbar the model's mean over the cycle,
///                  omega within the training trials' cadences (r is quadratic in it:
///                  beyond them, extrapolated), n the poses seen (the mean of the first ones)
///   (4) forecast   c_k = [V_f, V_l, Omega, m_h, m_p, m_r] + g . s(phi_t + omega k dt, omega);
///                  psi_k = psi_{k-1} + yaw_k dt (the pelvis, swinging) from
///                  psi_0 = A_t + rho sat(d_t) + (d_t - sat(d_t)): A_t the heading's time
///                  average over the window carried on to t at Omega, d_t = psi_t - A_t the
///                  pelvis's deviation from it, sat clamping it to +-2 sqrt(<u, u>) of (7)
///                  (beyond the swing's reach it is a turn begun, which the chords see a
///                  cycle later: held); the travel heading psibar_k = the cycle's mean
///                  heading carried on at Omega (it does not swing), x_k = x_{k-1} +
///                  H(psibar_k) [v_f, v_l]_k dt, the height c_k's
///   (5) std        from the tracker's own hindcasts: each pose against what (4) made H s
///                  before it said of it (its means, and the swing the person showed since,
///                  along the travel heading), e = floor(x_t - x_{t-H}) - that (and of the
///                  heading, and of the height), their mean absolute values m|e| followed
///                  as in (3), the model's frame noise counting as the first. The std is
///                  sqrt(pi / 2) m|e| (a normal's), the floor's per axis and the heading's
///                  scaled by k dt / H: a speed or turn error persists over half a second,
///                  so it grows with k. Not the root mean square: the misses' tails are
///                  heavier than a normal's, and +-2 of it covers 99 % of them.
///   (6) gains      how much of the model's swing this person shows, per channel:
///                  g = <s, c_t - means> / <s, s>, both followed as in (3) from the model's
///                  own swing power (g = 1), clamped to [0, 2]. A person's own sway and bob.
///   (7) skill      how far the swing of speed, sway and yaw predicts the motion 0.5 s on,
///                  from (5)'s hindcasts: x = the swing g . s integrated over one, y = what
///                  the means leave of the motion (the travel along and across the heading
///                  less V h; the heading's deviation d from its average carried on), and
///                  for the heading u = d at the hindcast's start; y ~ rho u + beta x by
///                  least squares on [0, 1]^2 over the sums <u, u>, <u, x>, <x, x>, <u, y>,
///                  <x, y> followed as in (5) from rho = beta = 0 (speed and sway: u = 0);
///                  (4) swings by beta g . s and keeps rho of the heading's deviation, and
///                  (2) takes beta g . s out of a partial cycle's means. A pelvis whose
///                  yaw swings as the model's does has rho = beta = 1; one that wanders out
///                  of step, rho = beta = 0: its average is then the best forecast, and
///                  holding where it is now misses by up to twice as much.
///                  (6) fits the channels frame by frame, and the yaw rate is the pelvis's
///                  noisiest channel, differentiated. From 0: the model's swing is other
///                  people's, and in a stream's first frames the filter's phase and
///                  cadence are not locked yet, so a swing is forecast once this person's
///                  hindcasts have shown it.
///
/// Without a pose (a source that sends none) the root starts at the origin, heading 0,
/// and the person's means are the model's at the cadence: the trajectory is then in the
/// body's own frame at the frame's time.
#pragma once

#include <Eigen/Core>
#include <array>
#include <limits>
#include <memory>
#include <vector>

#include "phasecast/model.h"

namespace phasecast {

struct RootTrackerConfig {
  double offset_time_s = 2.0;  ///< tau of (3) and (5): a few cycles of a person's gait
  double hindcast_s = 0.5;     ///< H of (5): the horizon the std is measured over
  double max_gap_s = 0.5;      ///< poses further apart than this start the history afresh
  double max_speed_m_s = 15.0; ///< a body root faster than this between two poses has jumped (a sprinter peaks at 12)
};

/// The root over the forecast's N steps.
struct RootForecast {
  Eigen::Matrix3Xd position_m;   ///< 3 x N, world frame (the body's, without a pose)
  Eigen::VectorXd heading_rad;   ///< N, about the up axis (root_motion.h (2)), unwrapped from the last
  Eigen::VectorXd position_sd_m; ///< N, per floor axis
  Eigen::VectorXd heading_sd_rad;///< N
  Eigen::VectorXd height_sd_m;   ///< N, along the up axis
  Eigen::MatrixXd channels;      ///< kRootMotionChannels x N: c_k of (4)
  /// The root at the frame's own time (step 0): the latest pose's position and heading, or
  /// without a pose the origin on the floor and heading 0; the height (without a pose) and
  /// the tilts are (4)'s at the frame's phase.
  Eigen::Vector3d now_position_m = Eigen::Vector3d::Zero();
  double now_heading_rad = 0.0;
  Eigen::Matrix<double, kRootMotionChannels, 1> now_channels =
      Eigen::Matrix<double, kRootMotionChannels, 1>::Zero();
  void resize(int steps);
};

class RootTracker {
 public:
  /// Poses kept (allocated at the first): 2.1 s at 240 Hz, 4.3 s at 120, a slow walk's cycle and H beyond.
  static constexpr int kHistory = 512;

  /// Precondition: the model has root motion (throws Error otherwise).
  RootTracker(std::shared_ptr<const Model> model, const RootTrackerConfig& config);

  void reset();
  /// Whether a pose has been seen since the last reset (or drop_pose()), and when.
  bool has_pose() const { return count_ > 0; }
  double pose_time_s() const { return latest().t_s; }
  /// Forget the poses but not the person's means: the forecast starts from the origin
  /// again (a source that stopped sending its root).
  void drop_pose() { count_ = 0, cycle_ok_ = false; }
  /// The person's means (2)-(3) less the model's at the cadence of the latest pose:
  /// kRootMotionChannels, zero before any pose, and the floor's three while the latest
  /// window is too short. Computed when asked (tests and diagnostics read it).
  Eigen::VectorXd offsets() const;

  /// A frame's pose at t_s, with the filter's phase and cadence (rad/s) after it: (1)-(3), (5).
  void observe(double t_s, const RootPose& pose, double phi, double omega);

  /// (4)-(5) from phase phi and cadence omega (rad/s), N steps of dt_s, into `out`
  /// (resized only when N differs).
  void forecast(double phi, double omega, int steps, double dt_s, RootForecast& out) const;

 private:
  struct Sample {
    double t_s = 0.0;
    Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
    double heading_rad = 0.0;   // unwrapped along the history
    double swing_height = 0.0;  // the height's g . s
    Eigen::Matrix<double, kRootMotionChannels, 1> swing_integral =
        Eigen::Matrix<double, kRootMotionChannels, 1>::Zero();  // of g . s dt along the history (trapezoids)
    double heading_integral = 0.0;  // of the unwrapped heading dt along the history (trapezoids)
  };
  /// (2) over the window ending at sample `end` (0: the latest): the mean floor velocity on
  /// the mean heading's axes and the turn rate; false when the history is too short.
  struct CycleMeans {
    double forward_m_s = 0.0, lateral_m_s = 0.0, turn_rad_s = 0.0;
    double heading_rad = 0.0, time_s = 0.0;  // the window's mean heading, and its middle
    double average_heading_rad = 0.0;  // the heading's time average over the window: no swing in it
  };
  bool cycle_means(int end, double omega, CycleMeans& out) const;
  /// The pelvis's heading at `at` less the window's average carried on to it at the turn rate (rad).
  static double deviation(const CycleMeans& cycle, const Sample& at);
  /// (4): what the forecast keeps of a heading deviation d (rad) 0.5 s on, rho sat(d) + (d - sat(d)).
  double kept_deviation(double d) const;
  /// (2)'s Omega at sample `end` for a cycle of `period` s (rad/s).
  double turn_rate(int end, double period) const;
  /// (6): the person's swing gains from this frame's step channels `step`.
  void follow_gains(const Eigen::Ref<const Eigen::VectorXd>& step, double a);
  /// (5): the latest pose against the forecast made H s before it.
  void hindcast(double omega, double a);
  const Sample& sample(int back) const { return ring_[static_cast<size_t>((head_ + kHistory - back) % kHistory)]; }
  const Sample& latest() const { return sample(0); }
  /// The newest sample at or before t_s (the oldest when none is): its index back.
  int back_to(double t_s) const;
  /// The model's swing s(phi, omega) = r(phi, omega) - rbar(omega) into `out`, at omega
  /// within the training trials' cadences.
  void swing(double phi, double omega, Eigen::Ref<Eigen::VectorXd> out) const;
  /// rbar(omega): the model's mean of each root-motion channel at cadence omega.
  Eigen::Matrix<double, kRootMotionChannels, 1> mean_at(double omega) const;

  std::shared_ptr<const Model> model_;
  const RootModel& root_;
  const int up_, floor_a_, floor_b_;  // the up axis, and the floor's two (root_motion.h (2))
  RootTrackerConfig cfg_;
  Eigen::Matrix<double, RootModel::kBases, Eigen::Dynamic> base_means_;  // rbar's coefficients, kBases x 6
  // The training trials' cadences, Model::omega_min .. omega_max (rad/s): the swing is read
  // within them (a model that states none, at any cadence).
  double swing_omega_lo_ = 0.0, swing_omega_hi_ = std::numeric_limits<double>::infinity();
  std::vector<Sample> ring_;
  int head_ = 0, count_ = 0;
  long seen_ = 0, hindcasts_ = 0;  // n of (3) and of (5)
  Eigen::VectorXd mean_, swing_;  // kRootMotionChannels: m of (3) (height, pitch, roll), work space
  // (2) over the window ending at the latest pose, at the cadence it was observed with:
  // computed once a pose, and read by the gains, the offsets and the forecast.
  CycleMeans cycle_;
  double cycle_omega_ = 0.0;
  bool cycle_ok_ = false;
  Eigen::VectorXd swing_power_, swing_xy_, swing_xx_, gain_;  // (6): the prior, the sums, g
  Eigen::Matrix3d previous_orientation_ = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, kRootMotionChannels, 1> last_swing_ = Eigen::Matrix<double, kRootMotionChannels, 1>::Zero();
  double floor_abs_ = 0.0, heading_abs_ = 0.0, height_abs_ = 0.0;  // (5): mean |miss| over H, m per axis, rad, m
  /// (7): how far one channel's swing x, and its deviation u held from now, predict what
  /// its means leave of the motion 0.5 s on, y ~ rho u + beta x: least squares over the
  /// hindcasts with rho and beta in [0, 1]. A channel without a deviation has u = 0, rho 0.
  struct SwingSkill {
    double uu = 0.0, ux = 0.0, xx = 0.0, uy = 0.0, xy = 0.0, rho = 0.0, beta = 0.0;
    void follow(double u, double x, double y, double b, bool first);
  };
  std::array<SwingSkill, 3> skill_{};  // forward, lateral, yaw rate
  /// c's forward, lateral and yaw rate: the means `base` plus beta of their swing.
  void weigh(const Eigen::Matrix<double, kRootMotionChannels, 1>& base, Eigen::Matrix<double, kRootMotionChannels, 1>& c) const;
};

}  // namespace phasecast
