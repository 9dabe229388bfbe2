/// @file
/// The per-stream on-line estimator: EKF over [omega, phi] (E-step) plus on-line EM
/// with a forgetting factor over the style (M-step), and N-step forecasts with a
/// per-channel standard deviation (paper section 3, appendix A; docs/algorithm.md, sections 3-4).
///
/// One Estimator per tracked person. It holds no lock and allocates nothing per frame
/// after construction; the Model and BasisTable it reads are shared and immutable, so
/// many estimators may run on many threads.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "phasecast/basis.h"
#include "phasecast/estimator/acquisition.h"
#include "phasecast/estimator/change_detector.h"
#include "phasecast/estimator/cycle_memory.h"
#include "phasecast/estimator/forecast_noise.h"
#include "phasecast/estimator/forecaster.h"
#include "phasecast/estimator/frame_history.h"
#include "phasecast/estimator/hold_fallback.h"
#include "phasecast/estimator/lock_stability.h"
#include "phasecast/estimator/measurement.h"
#include "phasecast/estimator/online_em.h"
#include "phasecast/estimator/residual_carry.h"
#include "phasecast/estimator/root_tracker.h"
#include "phasecast/filter.h"
#include "phasecast/model.h"

namespace phasecast {

/// `paper`: sections 2-4 as written (style prior towards 0, no offsets, no robust
/// weighting, no change detection, no omega clamp; the phase grid initialisation is
/// kept because the EKF cannot start without it). `product`: the default, with every
/// addition of docs/algorithm.md, section 4.
enum class Preset { kPaper, kProduct };

/// Parse "paper" / "default"; throws Error on anything else.
Preset parse_preset(const std::string& name);

struct EstimatorConfig {
  bool adapt = true;         ///< run the M-step (false: the "average model" baseline)
  double forgetting = 0.95;  ///< lambda of the on-line EM (eq. 14-16) per frame at the model's rate (a frame dt s
                             ///< after the last: lambda^(dt rate), the same memory in seconds at any frame rate);
                             ///< 1 = no forgetting
  EmConfig em;               ///< the M-step's style prior and offsets
  bool robust = true;                   ///< Cauchy weights on normalised per-channel residuals
  double robust_scale = 3.0;            ///< Cauchy scale, in standard deviations
  double gate_level = 8.0;              ///< reject a frame whose median |normalised residual| exceeds this
  ChangeConfig change;                  ///< re-initialise on a sudden rise of the innovation level
  bool clamp_omega = true;              ///< keep omega in [0.5 omega_min, 2 omega_max] of training
  double q_scale = 0.05;                ///< multiplies the model's Q in the filter (smaller Q forecasts better)
  double forecast_q_scale = 0.1;        ///< multiplies it in the forecast's spread: how far the phase may wander
                                        ///< over the horizon, which the filter's smoothing choice does not say
  double r_floor_scale = 1.0;           ///< multiplies the model's R as the floor of the adapted R
  double r_min_deg = 0.1;               ///< and no channel's noise sd below this, degrees: a channel constant
                                        ///< in training (CMU's clavicle ry and rz) has R ~ 1e-28 deg^2 and
                                        ///< would weigh 1e28 times the others in every sum
  double r_adapt_s = 2.0;               ///< time constant of the on-line R estimate, seconds (0: off)
  double forecast_r_s = 0.5;  ///< time constant of the forecast's own noise per channel, seconds (ForecastNoise);
                              ///< 0: the filter's R (model-only innovations), as the paper
  CycleMemoryConfig cycle_memory;       ///< the person's own mean pose per phase
  double unseen_shrink = 0.5;  ///< where the cycle memory does not know a phase yet (trust g < 1), the forecast's
                               ///< move from the current pose, m = mu - y_t, is taken back by unseen_shrink (1 - g)
                               ///< var / (var + m^2), var its stated variance: a new person's first cycle is the
                               ///< model's guess, and a large move stated with a wide spread is partly no move;
                               ///< 0: off, as the paper
  CarryConfig carry;                    ///< the latest residual carried into the forecast
  double max_gap_s = 0.5;               ///< a gap between frames longer than this re-initialises
  double warmup_s = 0.2;                ///< status is `warming` for this long after (re)initialisation
  int history_frames = 12;              ///< recent frames the search for lock is made on
  double speed_check_s = 0.6;           ///< a re-acquired lock must explain this much of the past better than the track
  bool relock = true;                   ///< re-acquire when omega leaves [kRelockLow min, kRelockHigh max] of training
  HoldConfig hold;                      ///< forecasts towards the current pose when holding it predicts better
  StabilityConfig stability;            ///< re-initialisations that make the status `lost`
  RootTrackerConfig root;               ///< the person's own root motion (a model with root motion)

  static EstimatorConfig preset(Preset p);
  /// Throws Error naming the first setting out of its range (a value that would make the
  /// estimator divide by zero, size a buffer negatively or never forget). The Estimator
  /// and fit_offline call it; a caller may too, before it builds many estimators.
  void validate() const;
};

/// The floor of the adapted R per channel, degrees^2 (D): the model's R times
/// r_floor_scale, and at least r_min_deg^2.
Eigen::VectorXd noise_floor_deg2(const Model& model, const EstimatorConfig& config);

enum class TrackStatus { kWarming, kTracking, kLost };
const char* to_string(TrackStatus s);

/// What one update did.
struct UpdateResult {
  bool initialised = false;  ///< the phase was (re)initialised on this frame
  bool accepted = false;     ///< the measurement update ran (false: gated, or no channel observed)
  bool change = false;       ///< the change detector fired
  bool relocked = false;     ///< lock was lost (implausible speed) and re-acquired
  int observed = 0;          ///< channels observed in the frame
};

class Estimator {
 public:
  static constexpr double kMaxFrameWorth = 4.0;  ///< most model-rate frames one frame counts for after a gap

  Estimator(std::shared_ptr<const Model> model, std::shared_ptr<const BasisTable> table,
            const EstimatorConfig& config = {});

  /// Feed a frame at time t (seconds, increasing) with D angles in degrees (NaN =
  /// channel not observed) and, optionally, the body root's world pose. Throws Error if t
  /// does not increase, the size is wrong or the pose is not finite and orthonormal (the
  /// state is untouched then). A model without root motion ignores the pose.
  UpdateResult update(double t_s, const Eigen::Ref<const Eigen::VectorXd>& angles_deg,
                      const RootPose* root_pose = nullptr);

  /// Forecast `steps` steps of `dt_s` seconds from the current state into `out`
  /// (resized once; no allocation when called again with the same size).
  void forecast(int steps, double dt_s, Forecast& out) const;

  /// Whether the model forecasts the root (forecast_root()).
  bool has_root_motion() const { return root_.has_value(); }
  /// The root's trajectory over `steps` steps of `dt_s` (root_tracker.h): from the latest
  /// pose, or from the origin at heading 0 when the stream sent none within the tracker's
  /// max_gap_s. Preconditions: has_root_motion(), a frame seen (throws Error otherwise).
  void forecast_root(int steps, double dt_s, RootForecast& out) const;
  const RootTracker* root_tracker() const { return root_ ? &*root_ : nullptr; }

  /// Forget everything: the next frame initialises afresh at any time.
  void reset();

  bool initialised() const { return initialised_; }
  double time() const { return t_; }
  double phase() const { return ekf_.phase(); }  ///< rad, [0, 2 pi)
  double omega() const { return ekf_.omega(); }  ///< rad/s
  const Eigen::Matrix2d& covariance() const { return ekf_.covariance(); }
  const Eigen::VectorXd& style() const { return em_.style(); }   ///< J
  const Eigen::VectorXd& offset() const { return em_.offset(); }  ///< D, degrees
  TrackStatus status() const;
  std::uint64_t frames() const { return frames_; }
  const EstimatorConfig& config() const { return cfg_; }
  const CycleMemory& cycle_memory() const { return memory_; }

 private:
  /// Throws Error on a frame update() cannot take (its size, its time, its root pose).
  void check_frame(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, const RootPose* root_pose) const;
  /// Steps (1)-(9) of update() on the angles.
  UpdateResult update_angles(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y);
  /// Step (10): the root pose into the root tracker, at the phase after the frame.
  void update_root(double t_s, const RootPose* root_pose);
  /// Step (1): the filter's prediction to t_s, or a new track on y when there is none (or
  /// after a gap; res.initialised then). Returns the time since the last frame the
  /// filter predicted over, s (0 at a new track).
  double predict(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, UpdateResult& res);
  /// How many frames at the model's rate a frame dt s after the last counts for.
  double frame_worth(double dt) const;
  /// Start a track by the acquisition's search on the `recent` latest frames (1: y alone).
  void initialise(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent);
  void start_track(double t_s, const Lock& lock);
  /// The lost-lock check after the update: true if the track was re-acquired.
  bool relock(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y);
  /// The measurement at the predicted state; the change detector's level. Returns the
  /// median |normalised residual| (the gate's level).
  double linearise(const Eigen::Ref<const Eigen::VectorXd>& y, double info);
  /// What the acquisition scores frames against: the current style, offsets and R.
  SearchModel search_model() const { return {em_.style(), em_.offset(), measurement_.noise_deg2()}; }
  /// Before a re-initialisation that may be another person (or motion): restart the style
  /// statistics, the offsets and the adapted R.
  void forget_the_person();
  /// The M-step on frame y, which counts u frames at the model's rate (dt rate).
  void m_step(const Eigen::Ref<const Eigen::VectorXd>& y, double u);
  /// The frame against what the forecast would have said for it at the predicted phase
  /// phi_prior (the measurement's pose), dt s after the last frame.
  void update_forecast_noise(double phi_prior, double dt);
  /// The residual after the update into the carry, and the frame into the cycle memory.
  void update_residual(const Eigen::Ref<const Eigen::VectorXd>& frame, double dt);
  /// The hold fallback: score this frame, then predict t + h for its next score.
  void arbitrate(double t_s, double dt, const Eigen::Ref<const Eigen::VectorXd>& y);

  std::shared_ptr<const Model> model_;
  std::shared_ptr<const BasisTable> table_;
  EstimatorConfig cfg_;
  int D_, J_;
  ProcessNoise q_, q_forecast_;
  double omega_lo_, omega_hi_;

  // State.
  bool initialised_ = false;
  double t_ = 0.0, t_init_ = 0.0, t_start_ = 0.0;  // s: last frame, last (re)initialisation, start of the track
  std::uint64_t frames_ = 0;
  PhaseEkf ekf_;
  double last_level_ = 0.0;  // median |normalised residual| of the last frame
  int rejected_run_ = 0;     // consecutive gated frames
  FrameHistory history_;
  Measurement measurement_;
  Acquisition acquisition_;
  ChangeDetector change_;
  LockStability stability_;
  ForecastNoise forecast_noise_;
  CycleMemory memory_;
  ResidualCarry carry_;
  HoldFallback hold_;
  OnlineEm em_;
  mutable Forecaster forecaster_;  // its work space changes with every forecast, the state never
  std::optional<RootTracker> root_;  // with a model that has root motion
  // Work space (no per-frame allocation).
  Eigen::MatrixXd M_;                // D x J: the basis at the posterior phase
  Eigen::VectorXd mu_, dmu_;         // D: the model's pose at the hold fallback's horizon (arbitrate)
  Eigen::VectorXf pulled_f_;        // D: the memory-pulled pose of the frame (update_residual)
  Eigen::VectorXd mw_;              // D: M w, when the M-step does not run (adapt off)
  Eigen::VectorXd inlier_;          // D: the frame without its outlying channels (NaN there)
};

}  // namespace phasecast
