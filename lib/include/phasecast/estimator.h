/// @file
/// The per-stream on-line estimator: EKF over [omega, phi] (E-step) plus on-line EM
/// with a forgetting factor over the style (M-step), and N-step forecasts with a
/// per-channel standard deviation (paper section 3, appendix A; ALGORITHM.md 4-5).
///
/// One Estimator per tracked person. It holds no lock and allocates nothing per frame
/// after construction; the Model and BasisTable it reads are shared and immutable, so
/// many estimators may run on many threads.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>

#include "phasecast/basis.h"
#include "phasecast/filter.h"
#include "phasecast/model.h"

namespace phasecast {

/// `paper`: sections 2-4 as written (style prior towards 0, no offsets, no robust
/// weighting, no change detection, no omega clamp; the phase grid initialisation is
/// kept because the EKF cannot start without it). `product`: the default, with every
/// addition of ALGORITHM.md section 5.
enum class Preset { kPaper, kProduct };

/// Parse "paper" / "default"; throws Error on anything else.
Preset parse_preset(const std::string& name);

struct EstimatorConfig {
  bool adapt = true;         ///< run the M-step (false: the "average model" baseline)
  double forgetting = 0.95;  ///< lambda of the on-line EM (eq. 14-16) per frame at the model's rate (a frame dt s
                             ///< after the last: lambda^(dt rate), the same memory in seconds at any frame rate);
                             ///< 1 = no forgetting (README: chosen by eval)
  double style_prior_frames = 0.01;     ///< ridge on the style, in frames' worth of the current frame
  bool style_prior_at_mean = true;      ///< shrink w towards the training mean (else towards 0)
  bool offsets = true;                  ///< adapt a per-channel offset b: y = M(phi) w + b
  double offset_prior_frames = 20.0;    ///< ridge of b towards 0: pseudo-frames of 0 at the start (frames at the
                                        ///< model's rate, as are the statistics), forgotten like data (README:
                                        ///< chosen by leave-one-subject-out evaluation)
  double snap_deg = 90.0;               ///< a channel off by more than this for snap_frames frames...
  int snap_frames = 3;                  ///< ...takes the whole difference into its offset at once
  bool robust = true;                   ///< Cauchy weights on normalised per-channel residuals
  double robust_scale = 3.0;            ///< Cauchy scale, in standard deviations
  double gate_level = 8.0;              ///< reject a frame whose median |normalised residual| exceeds this
  bool change_detection = true;         ///< re-initialise on a sudden rise of the innovation level
  double change_ratio = 3.0;            ///< short-term level / long-run level that signals a change
  double change_floor = 1.5;            ///< ... and the short-term level must exceed this
  int change_frames = 4;                ///< frames in the short-term level
  double change_quantile = 0.75;        ///< quantile of |z| over channels the detector watches (floor,
                                        ///< ratio and cap are stated for the median and scaled to it)
  bool reset_offsets_on_change = true;  ///< forget offsets and adapted R at a change (another person?)
  double long_run_s = 1.0;              ///< time constant of the long-run level, seconds
  bool clamp_omega = true;              ///< keep omega in [0.5 omega_min, 2 omega_max] of training
  double q_scale = 0.05;                ///< multiplies the model's Q in the filter (ALGORITHM.md 5: smaller Q
                                        ///< forecasts better; README: chosen by leave-one-subject-out evaluation)
  double forecast_q_scale = 0.1;        ///< multiplies it in the forecast's spread: how far the phase may wander
                                        ///< over the horizon, which the filter's smoothing choice does not say
  double r_floor_scale = 1.0;           ///< multiplies the model's R as the floor of the adapted R
  double r_min_deg = 0.1;               ///< and no channel's noise sd below this, degrees: a channel constant
                                        ///< in training (CMU's clavicle ry and rz) has R ~ 1e-28 deg^2 and
                                        ///< would weigh 1e28 times the others in every sum
  double r_adapt_s = 2.0;               ///< time constant of the on-line R estimate, seconds (0: off)
  double forecast_r_s = 0.5;  ///< time constant of the forecast's own noise per channel, seconds: the variance of
                              ///< what the forecast would have said for each frame (the memory-pulled pose at the
                              ///< predicted phase, the hold applied), floored at r_min_deg^2; 0: the filter's R
                              ///< (model-only innovations), as the paper (README: chosen on the coverage of
                              ///< leave-one-subject-out evaluation)
  bool cycle_memory = true;             ///< learn the person's own mean pose per phase, move forecasts towards it
  int cycle_bins = 16;                  ///< phase bins of that memory (linear interpolation between them)
  double cycle_memory_s = 3.0;          ///< its time constant, seconds (a few cycles of the same person)
  double cycle_prior_cycles = 0.25;  ///< a bin seen in N cycles moves the forecast N / (N + this) of the way to its
                                     ///< mean (README: chosen by leave-one-subject-out evaluation)
  double unseen_shrink = 0.5;        ///< where the cycle memory does not know a phase yet (trust g < 1), the forecast's
                               ///< move from the current pose, m = mu - y_t, is taken back by unseen_shrink (1 - g)
                               ///< var / (var + m^2), var its stated variance: a new person's first cycle is the
                               ///< model's guess, and a large move stated with a wide spread is partly no move
                               ///< (README: chosen by leave-one-subject-out evaluation); 0: off, as the paper
  bool residual_ar = true;          ///< carry the last residual into the forecast, by regression per lag
  double residual_horizon_s = 0.5;  ///< the carry's reach: lags up to this are learned (per frame of the stream,
                                    ///< up to 120 frames per second; a faster stream's reach is shorter)
  double residual_memory_s = 2.0;   ///< time constant of the regression statistics, seconds
  double max_gap_s = 0.5;           ///< a gap between frames longer than this re-initialises
  double warmup_s = 0.2;            ///< status is `warming` for this long after (re)initialisation
  double init_omega_sd = 0.0;       ///< prior sd of omega at (re)initialisation, rad/s (0: training spread)
  int init_phases = 128;            ///< phase grid of the initialisation
  int init_speeds = 7;              ///< omega grid of the re-initialisation on recent frames
  int history_frames = 12;          ///< recent frames the search for lock is made on
  double speed_check_s = 0.6;       ///< a re-acquired lock must explain this much of the past better than the track
  bool relock = true;               ///< re-acquire when omega leaves [0.75 min, 1.33 max] of training
  bool hold_fallback = true;        ///< move forecasts towards the current pose when holding it has lately
                                    ///< predicted better than the model (a person who stops)
  double hold_score_s = 0.2;        ///< the horizon both are scored at on the stream's own frames, seconds
  double hold_memory_s = 0.3;       ///< time constant of those scores, seconds
  double hold_still_deg = 3.0;      ///< a pose that moves less than this (RMS over hold_score_s) is held still
  int unstable_reinits = 3;         ///< this many re-initialisations (changes, relocks)...
  double unstable_window_s = 2.0;   ///< ...within this many seconds: status `lost` (not periodic motion)...
  double unstable_hold_s = 0.5;     ///< ...until this long has passed without another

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
  double level = 0.0;        ///< median |normalised residual| of the frame
};

/// N-step forecast; column k - 1 is step k (1..N) at t + k dt, so the column-major
/// storage is step-major as on the wire. Single precision, as sent.
struct Forecast {
  double dt_s = 0.0;
  Eigen::MatrixXf mean;  ///< D x N, degrees
  Eigen::MatrixXf std;   ///< D x N, degrees
};

class Estimator {
 public:
  Estimator(std::shared_ptr<const Model> model, std::shared_ptr<const BasisTable> table,
            const EstimatorConfig& config = {});

  /// Feed a frame at time t (seconds, increasing) with D angles in degrees (NaN =
  /// channel not observed). Throws Error if t does not increase or the size is wrong
  /// (the state is untouched then).
  UpdateResult update(double t_s, const Eigen::Ref<const Eigen::VectorXd>& angles_deg);

  /// Forecast `steps` steps of `dt_s` seconds from the current state into `out`
  /// (resized once; no allocation when called again with the same size).
  void forecast(int steps, double dt_s, Forecast& out) const;

  /// Forget everything: the next frame initialises afresh at any time.
  void reset();

  bool initialised() const { return initialised_; }
  double time() const { return t_; }
  double phase() const { return ekf_.phase(); }  ///< rad, [0, 2 pi)
  double omega() const { return ekf_.omega(); }  ///< rad/s
  const Eigen::Matrix2d& covariance() const { return ekf_.covariance(); }
  const Eigen::VectorXd& style() const { return w_; }   ///< J
  const Eigen::VectorXd& offset() const { return b_; }  ///< D, degrees
  TrackStatus status() const;
  double fit_rms_deg() const { return fit_rms_; }  ///< RMS innovation of the last frame, degrees
  std::uint64_t frames() const { return frames_; }
  const EstimatorConfig& config() const { return cfg_; }
  /// How far the cycle memory moves a forecast at phase phi (rad) towards the person's
  /// remembered pose in `channel`: N / (N + cycle_prior_cycles), N its visits; 0 unvisited.
  double cycle_memory_weight(double phi, int channel) const;

 private:
  /// Grid search over phase (one frame) or phase x speed (the `recent` latest frames).
  void initialise(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent);
  /// Best phase and speed of a phase x speed grid (speeds in [omega_lo, omega_hi], rad/s)
  /// on the `recent` latest frames, or of a phase grid on y alone; returns its cost.
  double grid_search(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent, double omega_lo,
                     double omega_hi, int speeds, double& best_phi, double& best_omega);
  /// Robust cost of the track (phase phi at t_s, speed omega) on the `frames` latest frames;
  /// `as_run`: at the phases the filter had after each frame of this track, where it has them.
  double track_cost(double t_s, double phi, double omega, int frames, bool as_run = false);
  int frames_within(double t_s, double seconds) const;  // latest frames of the ring within `seconds` of t_s
  void start_track(double t_s, double phi, double omega);
  /// The lost-lock check after the update: true if the track was re-acquired.
  bool relock(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y);
  double robust_cost(double phi, const Eigen::Ref<const Eigen::VectorXd>& y);
  /// Innovation r_, normalised residuals z_, robust weights and the frame's precision
  /// rinv_ (filter_rinv_ = info x it) at the predicted state; returns the median |z|.
  double linearise(const Eigen::Ref<const Eigen::VectorXd>& y, double info);
  /// Pushes the frame's change level; true when the short-term level has risen over
  /// change_ratio x its long-run value and above the floor (a walk -> run, a new person).
  bool change_detected();
  void restart_statistics();
  /// Before a re-initialisation that may be another person (or motion): restart the style
  /// statistics and, with reset_offsets_on_change, the offsets and the adapted R.
  void forget_the_person();
  /// The M-step on frame y, which counts u frames at the model's rate (dt rate).
  void m_step(const Eigen::Ref<const Eigen::VectorXd>& y, double u);
  void update_residual(const Eigen::Ref<const Eigen::VectorXd>& frame, double dt);
  /// The frame (seen_, y0_) against what the forecast would have said for it at the
  /// predicted phase phi_prior (mu_: the model's pose there), dt s after the last frame.
  void update_forecast_noise(double phi_prior, double dt);
  void restart_forecast_noise();         // back to the model's R, worth one frame
  const float* latest_residual() const;  // nullptr if none
  void clear_cycle_memory();
  void clear_cycle_memory(int channel);
  /// Add the frame y (D, degrees; channels not finite are skipped) at phase phi, dt s after the last.
  void update_cycle_memory(double phi, double dt, const Eigen::Ref<const Eigen::VectorXd>& y);
  // The cycle memory around one phase: the two bins and the position between them.
  struct CycleCell {
    const float *gm0, *gm1;  //< g T of the two bins (D each, degrees)
    const float *g0, *g1;    //< g of the two bins (D each)
    float frac;              //< position from bin 0 to bin 1, [0, 1)
    // Pose p of channel d (the model's, degrees) pulled towards the remembered one: p + g (T - p).
    float pull(int d, float p) const;
  };
  CycleCell cycle_cell(double phi) const;
  /// One forecast step over the D channels (the hot loop; see estimator.cpp; the other
  /// per-frame kernels are free functions there).
  static void forecast_step(int D, const float* b, const CycleCell& cell, float beta, const float* res, const float* r,
                            float r_keep, const float* r_young, float latent, const float* dmu, float p_phi,
                            const float* now, const float* shrink, float* mu, float* sd);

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
  Eigen::VectorXd w_, b_, r_eff_;  // style J; offset D; adapted R (deg^2) D
  Eigen::VectorXd r_floor_;        // D: its floor, deg^2 (noise_floor_deg2)
  Eigen::VectorXf r_forecast_;     // D: the forecast's own noise, deg^2 (EstimatorConfig::forecast_r_s)
  Eigen::VectorXf r_forecast_n_;   // D: the weight behind it, 1 = a full time constant of frames
  Eigen::MatrixXf forecast_noise_work_;  // D x 2: work space of its update
  double fit_rms_ = 0.0;
  double last_level_ = 0.0;    // median |normalised residual| of the last frame
  int rejected_run_ = 0;       // consecutive gated frames
  int implausible_run_ = 0;    // consecutive frames with omega outside the training range
  double speed_kept_t_ = 0.0;  // s: when a relock check last kept the track's odd speed
  double still_t_ = 0.0;       // s: when the held pose last had the larger share of the forecast
  double omega_mean_ = 0.0;    // mean training omega, rad/s: the initial speed
  double omega_spread_ = 0.0;  // its standard deviation over the training trials, rad/s
  // On-line EM statistics as discounted sums (eq. 25-28, see m_step).
  Eigen::MatrixXd G_;  // J x J: sum lambda^(t-s) M^T L M
  Eigen::VectorXd g_;  // J:     sum lambda^(t-s) M^T L (y - b)
  Eigen::VectorXd zero_style_;
  Eigen::VectorXd b_sum_;     // D: forgetting sum of u y_d (plus the prior's zeros; see m_step)
  Eigen::MatrixXd b_basis_;     // D x J: row d the forgetting sum of u M_d
  Eigen::MatrixXd b_weighted_;  // D x J: row d the forgetting sum of u L_d M_d (the style's weights)
  Eigen::MatrixXd b_scaled_;    // D x J: C / N, row d the channel's mean of M (work space)
  Eigen::VectorXd b_wsum_;      // D: forgetting sum of u L_d (the style's weight of channel d)
  Eigen::VectorXd b_wysum_;     // D: forgetting sum of u L_d y_d
  Eigen::VectorXd b_wcount_;    // D: forgetting count of the frames in those sums
  Eigen::VectorXd b_prior_;     // D: the prior's pseudo-frames left in b_count_ (forgotten with it)
  Eigen::VectorXd b_lambda_;    // D: work space, Lambda (see m_step)
  Eigen::MatrixXd b_cross_;     // D x J: work space, A = H - Lambda c / 2 (see m_step)
  Eigen::VectorXd b_rhs_;       // D: work space
  Eigen::VectorXd b_keep_, b_add_, b_y_, b_inv_n_;  // D, work space: a frame's decay, count and clamped y; 1 / N
  Eigen::VectorXd b_count_;   // D: forgetting count of frames (plus the prior's pseudo-frames)
  Eigen::VectorXd snap_run_;  // D:     consecutive frames a channel was off by more than snap_deg
  Eigen::VectorXd spike_run_;  // D:    consecutive frames a channel's |z| exceeded gate_level
  // Residual carry (beyond the paper): the model's error at the current phase persists
  // for a while, so the forecast at t + tau adds beta(tau) e_t, with beta_k the regression
  // of e_{t+k} on e_t pooled over channels at lag k frames, learned on-line from the
  // stream's own residuals, and beta(tau) read at tau / (the stream's frame interval).
  Eigen::MatrixXf resid_hist_;                  // D x (L + 1): ring of recent residuals, degrees (0 = unobserved)
  Eigen::VectorXd resid_norm2_;                 // L + 1: |e|^2 of each ring column
  Eigen::VectorXd resid_xy_, resid_xx_, beta_;  // L each
  int resid_count_ = 0, resid_next_ = 0;
  int resid_lags_ = 0;         // lags learned now: residual_horizon_s at the stream's rate, <= L
  double frame_dt_ = 0.0;      // the stream's frame interval, s: the median of the last few
  Eigen::Matrix<double, 9, 1> recent_dt_, sorted_dt_;  // ring of the last intervals, s (a drop is an outlier)
  int dt_count_ = 0;
  void note_interval(double dt);
  float carry(double lag) const;  // beta(tau) at lag = tau / the stream's frame interval (frames)
  // Cycle memory (beyond the paper): a new person's shape differs from every style
  // combination in ways that repeat every cycle. Remember the person's own mean pose
  // T(phi) per phase bin (a discounted sum S of frames over a discounted count N of visits, decayed
  // lazily per bin) and move the forecast from the model towards it as the bin fills:
  // mean + g (T - mean), g = N / (N + prior). Only g and g T are stored (N and S follow).
  // It is kept in pose space, not as a residual, so it does not go stale while the style
  // and offsets move; it only reads the filter's phase, never feeds back into it, so it
  // cannot trade off against the phase or the style (a per-stream shape term inside the
  // filter did, and lost). The residual carry works on what it leaves. Cleared at every
  // (re)initialisation.
  Eigen::MatrixXf cyc_mean_;          // D x B: g T = S / (N + prior), degrees
  Eigen::MatrixXf cyc_gain_;          // D x B: g = N / (N + prior)
  Eigen::VectorXd cyc_time_;          // B: time of the bin's last visit, s
  Eigen::VectorXf cyc_y_, cyc_seen_;          // D: the frame (0 where missing) and its mask, work space
  Eigen::MatrixXf cyc_pend_n_, cyc_pend_s_;  // D x 2: the visit in progress of two bins (count, sum)
  int cyc_pend_bin_[2] = {-1, -1};           // their bins (-1: slot free)
  void commit_visit(int slot);               // add a finished visit to its bin
  mutable Eigen::VectorXf cyc_f_;     // D: work space
  // Hold fallback (beyond the paper): the model's prediction for t + h made at each frame
  // and the frame itself (what holding the pose predicts), scored when t + h arrives.
  Eigen::MatrixXf held_model_, held_frame_;  // D x P rings
  Eigen::VectorXd held_target_;              // P: the time each entry predicts, s
  int held_next_ = 0;
  double score_model_ = 0.0, score_hold_ = 0.0;  // discounted mean squared errors, deg^2
  int scores_ = 0;
  float hold_weight_ = 0.0f;  // share of the held pose in the forecast, [0, 1]
  void arbitrate(double t_s, double dt, const Eigen::Ref<const Eigen::VectorXd>& y);
  // Re-initialisations by change or relock (ring of their times, s): many in a short
  // while mean the motion is not one the model describes (a kick, a cartwheel).
  Eigen::VectorXd reinit_times_;
  int reinit_count_ = 0;
  void note_reinit(double t_s);
  bool unstable() const;  // re-initialised unstable_reinits times within the window, lately
  // Change detection.
  Eigen::VectorXd recent_levels_, sorted_levels_;  // ring of the last change_frames levels; work space
  int recent_count_ = 0;
  double long_level_ = 1.0;
  double change_level_ = 0.0;  // change_quantile of |z| of the last frame
  double change_floor_ = 0.0, change_cap_ = 0.0,
         change_start_ = 1.0;  // thresholds at that quantile
  // History for re-initialisation: ring of recent frames.
  Eigen::MatrixXd hist_y_;  // D x H
  Eigen::VectorXd hist_t_;  // H
  Eigen::VectorXd hist_phi_;  // H: the filter's phase after each frame, rad (NaN: not updated)
  int hist_count_ = 0, hist_next_ = 0;
  int hist_back(int back) const {  // ring index of the frame `back` frames ago (1: the latest)
    const int H = static_cast<int>(hist_t_.size());
    return (hist_next_ - back % H + H) % H;
  }
  // Work space (no per-frame allocation).
  mutable Eigen::MatrixXd M_;  // D x J
  mutable Eigen::VectorXd mu_, dmu_, r_, weight_, z_, sorted_;
  // The frame's per-channel precision, robust weight / R (1/deg^2; 0: unobserved). The
  // filter takes it times min(u, 1) (filter_rinv_, when that is below 1), the M-step
  // times u.
  mutable Eigen::VectorXd rinv_, filter_rinv_;
  mutable Eigen::MatrixXf dmu_steps_;  // D x steps: the forecast's d mu / d phi per step
  mutable Eigen::VectorXd latent_steps_;  // steps: its latent GP variance per step
  mutable Eigen::VectorXf b_f_, r_eff_f_, resid_f_, now_f_, shrink_f_;  // forecast work space (single precision)
  mutable Eigen::MatrixXd solve_;   // J x J (not symmetric: see m_step)
  mutable Eigen::VectorXd mw_, e_;  // D: M w (after the M-step: at its new style); L y
  Eigen::VectorXd inlier_;          // D: the frame without its outlying channels (NaN there)
  Eigen::VectorXd seen_, y0_;       // D: the frame's 0 / 1 observed weights, and its values with 0 where unobserved
  mutable Eigen::MatrixXd lm_;      // D x J: L M
  mutable Eigen::VectorXd wsol_;    // J
};

}  // namespace phasecast
