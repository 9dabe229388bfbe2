// The estimator's facade: its settings, its state's life cycle and the per-frame update,
// which reads as the paper's steps in order. The steps' bodies are components in
// estimator/: measurement (linearise, adapted R), acquisition (start and re-acquire),
// online_em (the M-step), forecaster, and those beyond the paper (cycle memory, residual
// carry, hold fallback, forecast noise, change detector, lock stability).
#include "phasecast/estimator.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "estimator/internal.h"
#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Largest |W^T W - I| entry of a root orientation taken as a rotation: a quaternion
// normalised in single precision is within 1e-6, a corrupt matrix far beyond.
constexpr double kMaxRootSkew = 1e-4;

/// The model, or an Error if there is none (the members built from it need it first).
std::shared_ptr<const Model> require_model(std::shared_ptr<const Model> model,
                                          const std::shared_ptr<const BasisTable>& table) {
  if (!model || !table) throw Error("Estimator: model and basis table are required");
  return model;
}

EstimatorConfig validated(const EstimatorConfig& config) {
  config.validate();
  return config;
}

double robust_scale_sd(const EstimatorConfig& c) { return c.robust ? c.robust_scale : 0.0; }

MeasurementConfig measurement_config(const EstimatorConfig& c) {
  return {robust_scale_sd(c), c.change.quantile, c.r_adapt_s};
}

AcquisitionConfig acquisition_config(const EstimatorConfig& c) {
  return {robust_scale_sd(c), c.history_frames, c.speed_check_s};
}

/// The recent frames kept: the lock search's, and speed_check_s of frames at up to
/// kHistoryRateHz (faster streams check a shorter past: 0.3 s at 240).
int history_capacity(const EstimatorConfig& c) {
  return std::max(c.history_frames, static_cast<int>(std::ceil(kHistoryRateHz * c.speed_check_s)));
}
}  // namespace

Preset parse_preset(const std::string& name) {
  if (name == "paper") return Preset::kPaper;
  if (name == "default" || name == "product") return Preset::kProduct;
  throw Error("unknown preset '" + name + "' (expected 'paper' or 'default')");
}

EstimatorConfig EstimatorConfig::preset(Preset p) {
  EstimatorConfig c;
  if (p == Preset::kPaper) {
    c.forgetting = 0.99;  // the paper's
    c.em.style_prior_at_mean = false;
    c.em.offsets = false;
    c.robust = false;
    c.gate_level = kInf;
    c.change.enabled = false;
    c.clamp_omega = false;
    c.q_scale = c.forecast_q_scale = 1.0;
    c.r_adapt_s = c.forecast_r_s = 0.0;
    c.carry.enabled = false;
    c.unseen_shrink = 0.0;
    c.cycle_memory.enabled = false;
    c.hold.enabled = false;
  }
  return c;
}

Eigen::VectorXd noise_floor_deg2(const Model& model, const EstimatorConfig& config) {
  return (model.r_deg2 * config.r_floor_scale).cwiseMax(config.r_min_deg * config.r_min_deg);
}

void EstimatorConfig::validate() const {
  auto require = [](bool ok, const char* setting, const char* range, double value) {
    if (ok) return;
    char got[32];
    std::snprintf(got, sizeof got, "%g", value);
    throw Error(std::string("estimator setting ") + setting + " must be " + range + ", got " + got);
  };
  require(forgetting > 0.0 && forgetting <= 1.0, "forgetting", "in (0, 1]", forgetting);
  // The offsets' and the robust weights' settings are read only while they are on; every
  // other setting sizes a buffer or divides, whichever features are on.
  if (em.offsets) {
    require(em.offset_prior_frames > 0.0, "em.offset_prior_frames", "> 0 (an unobserved channel's count)",
            em.offset_prior_frames);
    require(em.snap_frames >= 1, "em.snap_frames", ">= 1", em.snap_frames);
  }
  if (robust) require(robust_scale > 0.0, "robust_scale", "> 0", robust_scale);
  require(gate_level > 0.0, "gate_level", "> 0", gate_level);
  require(change.frames >= 1, "change.frames", ">= 1", change.frames);
  require(change.quantile > 0.0 && change.quantile < 1.0, "change.quantile", "in (0, 1)", change.quantile);
  require(q_scale > 0.0, "q_scale", "> 0", q_scale);
  require(forecast_q_scale > 0.0, "forecast_q_scale", "> 0", forecast_q_scale);
  require(r_floor_scale > 0.0, "r_floor_scale", "> 0 (R is a divisor)", r_floor_scale);
  require(r_min_deg > 0.0, "r_min_deg", "> 0 (R is a divisor)", r_min_deg);
  require(r_adapt_s >= 0.0, "r_adapt_s", ">= 0 (0: off)", r_adapt_s);
  require(forecast_r_s >= 0.0, "forecast_r_s", ">= 0 (0: the filter's R)", forecast_r_s);
  require(cycle_memory.bins >= 4, "cycle_memory.bins", ">= 4", cycle_memory.bins);
  require(cycle_memory.memory_s > 0.0, "cycle_memory.memory_s", "> 0", cycle_memory.memory_s);
  require(cycle_memory.prior_cycles > 0.0, "cycle_memory.prior_cycles", "> 0", cycle_memory.prior_cycles);
  require(unseen_shrink >= 0.0 && unseen_shrink <= 1.0, "unseen_shrink", "in [0, 1] (0: off)", unseen_shrink);
  require(carry.horizon_s > 0.0, "carry.horizon_s", "> 0", carry.horizon_s);
  require(max_gap_s > 0.0, "max_gap_s", "> 0", max_gap_s);
  require(warmup_s >= 0.0, "warmup_s", ">= 0", warmup_s);
  require(history_frames >= 1, "history_frames", ">= 1", history_frames);
  require(speed_check_s >= 0.0, "speed_check_s", ">= 0", speed_check_s);
  require(hold.memory_s > 0.0, "hold.memory_s", "> 0", hold.memory_s);
  require(stability.reinits >= 1, "stability.reinits", ">= 1", stability.reinits);
}

const char* to_string(TrackStatus s) {
  switch (s) {
    case TrackStatus::kWarming:
      return "warming";
    case TrackStatus::kTracking:
      return "tracking";
    case TrackStatus::kLost:
      return "lost";
  }
  return "lost";
}

Estimator::Estimator(std::shared_ptr<const Model> model, std::shared_ptr<const BasisTable> table,
                     const EstimatorConfig& config)
    : model_(require_model(std::move(model), table)),
      table_(std::move(table)),
      cfg_(validated(config)),
      D_(model_->channel_count()),
      J_(model_->style_count()),
      q_{model_->q_omega * cfg_.q_scale, model_->q_phase * cfg_.q_scale},
      q_forecast_{model_->q_omega * cfg_.forecast_q_scale, model_->q_phase * cfg_.forecast_q_scale},
      omega_lo_(cfg_.clamp_omega ? 0.5 * model_->omega_min : -kInf),
      omega_hi_(cfg_.clamp_omega ? 2.0 * model_->omega_max : kInf),
      history_(D_, history_capacity(cfg_)),
      measurement_(measurement_config(cfg_), noise_floor_deg2(*model_, cfg_)),
      acquisition_(model_, table_, acquisition_config(cfg_)),
      change_(cfg_.change, cfg_.gate_level),
      stability_(cfg_.stability),
      forecast_noise_(D_, cfg_.forecast_r_s, cfg_.r_min_deg, model_->rate_hz),
      memory_(D_, cfg_.cycle_memory),
      carry_(D_, cfg_.carry, model_->rate_hz),
      hold_(D_, cfg_.hold),
      em_(D_, cfg_.em, cfg_.forgetting, cfg_.gate_level, model_->mean_style),
      forecaster_(table_, q_forecast_, cfg_.unseen_shrink) {
  if (model_->root_motion) root_.emplace(model_, cfg_.root);
  if (table_->channels() != D_ || table_->styles() != J_)
    throw Error("Estimator: basis table does not match the model");
  // Work space, sized once: no allocation per frame.
  for (Eigen::VectorXd* v : {&mu_, &dmu_, &mw_, &inlier_}) v->resize(D_);
  pulled_f_.resize(D_);
  M_.resize(D_, J_);
  reset();
}

void Estimator::reset() {
  initialised_ = false;
  t_ = t_init_ = t_start_ = 0.0;
  frames_ = 0;
  last_level_ = 0.0;
  rejected_run_ = 0;
  history_.clear();
  measurement_.reset();
  acquisition_.reset();
  change_.reset();
  stability_.reset();
  forecast_noise_.restart(measurement_.floor_deg2());
  memory_.clear();
  carry_.reset();
  hold_.reset();
  ekf_.reset(acquisition_.omega_mean(), 0.0, Eigen::Matrix2d::Identity());
  em_.reset();
  if (root_) root_->reset();
}

TrackStatus Estimator::status() const {
  // Re-initialised again and again: whatever the warm-up says, the track is not locked.
  if (stability_.unstable(t_)) return TrackStatus::kLost;
  if (!initialised_ || t_ - t_init_ < cfg_.warmup_s) return TrackStatus::kWarming;
  if (rejected_run_ > 0 || last_level_ > cfg_.gate_level) return TrackStatus::kLost;
  return TrackStatus::kTracking;
}

void Estimator::check_frame(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, const RootPose* root_pose) const {
  if (y.size() != D_)
    throw Error("Estimator::update: frame has " + std::to_string(y.size()) + " channels, the model " +
                std::to_string(D_));
  if (!std::isfinite(t_s)) throw Error("Estimator::update: time is not finite");
  if (initialised_ && !(t_s > t_))
    throw Error("Estimator::update: time must increase (" + std::to_string(t_s) + " s after " + std::to_string(t_) +
                " s)");
  if (root_pose == nullptr) return;
  const double skew = (root_pose->orientation.transpose() * root_pose->orientation -
                       Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!root_pose->position_m.allFinite() || !(skew <= kMaxRootSkew) || !(root_pose->orientation.determinant() > 0.0))
    throw Error(fmt::format("Estimator::update: the root pose must be a finite position and a rotation, got position "
                            "({:g}, {:g}, {:g}) m and an orientation {:g} from orthonormal",
                            root_pose->position_m(0), root_pose->position_m(1), root_pose->position_m(2), skew));
}

double Estimator::frame_worth(double dt) const {
  // The frame counts u frames at the model's rate in the M-step's statistics (lambda^u
  // and u times its terms), so a stream at 30 or 120 frames per second learns as fast in
  // seconds; a frame after a gap counts at most kMaxFrameWorth. In the filter it counts
  // min(u, 1): the model's error is correlated over far longer than a frame, so a stream
  // at 120 frames per second carries no more information per second than one at 60 (R
  // was fitted at the model's rate), and a frame after a drop carries no more than one
  // frame's (docs/decisions.md: 30 / 60 / 120 Hz).
  return dt > 0.0 ? std::min(kMaxFrameWorth, dt * model_->rate_hz) : 1.0;
}

inline double Estimator::predict(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, UpdateResult& res) {
  const bool gap = initialised_ && t_s - t_ > cfg_.max_gap_s;
  if (initialised_ && !gap) {
    ekf_.predict(t_s - t_, q_);
    return t_s - t_;
  }
  if (res.observed == 0) return 0.0;  // nothing to start from: stay uninitialised
  if (gap) em_.restart();
  initialise(t_s, y, 1);
  t_start_ = t_s;
  res.initialised = true;
  return 0.0;
}

UpdateResult Estimator::update(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, const RootPose* root_pose) {
  check_frame(t_s, y, root_pose);
  const UpdateResult res = update_angles(t_s, y);
  // (10) Root: the pose's motion against the model's at the phase and cadence after the
  //      frame (root_tracker.h (1)-(3)).
  if (root_) update_root(t_s, root_pose);
  return res;
}

void Estimator::update_root(double t_s, const RootPose* root_pose) {
  if (root_pose == nullptr) {
    if (root_->has_pose() && t_s - root_->pose_time_s() > cfg_.root.max_gap_s) root_->drop_pose();
    return;
  }
  if (initialised_) root_->observe(t_s, *root_pose, ekf_.phase(), ekf_.omega());
}

void Estimator::forecast_root(int steps, double dt_s, RootForecast& out) const {
  if (!root_) throw Error("Estimator::forecast_root: the model has no root motion");
  if (!initialised_) throw Error("Estimator::forecast_root: no frame yet");
  root_->forecast(ekf_.phase(), ekf_.omega(), steps, dt_s, out);
}

UpdateResult Estimator::update_angles(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  UpdateResult res;
  res.observed = static_cast<int>(y.array().isFinite().count());
  if (res.observed > 0) history_.push(t_s, y);  // for a later re-acquisition

  // (1) Predict: x_{t|t-1} = A x_{t-1}, P = A P A^T + Q dt (eq. 17-18); or start a track
  //     by a grid search when there is none (the first frame, or after a gap).
  const double dt = predict(t_s, y, res);
  const double u = frame_worth(dt), info = std::min(1.0, u);
  t_ = t_s;
  ++frames_;
  if (res.observed == 0) return res;  // prediction only, or nothing to start from

  // (2) Linearise at the prediction: r = y - M(phi) w - b, z = r / sqrt(R + dmu^2 P_phiphi),
  //     robust weights (eq. 19).
  double level = linearise(y, info);
  // (3) A change (a walk -> run, another person): re-acquire on the frames since. Not
  //     while warming up: the level is still settling from the start.
  if (cfg_.change.enabled && !res.initialised && t_s - t_init_ >= cfg_.warmup_s && change_.fired()) {
    forget_the_person();
    initialise(t_s, y, cfg_.change.frames);
    stability_.note(t_s);
    res.change = res.initialised = true;
    level = linearise(y, info);
  }
  last_level_ = level;
  // (4) Gate: a corrupt frame moves neither the phase nor the style.
  if (level > cfg_.gate_level && !res.initialised) {
    ++rejected_run_;
    return res;
  }
  rejected_run_ = 0;
  // (5) Correct: x_t = x_{t|t-1} + K r in information form (eq. 20-23).
  const double phi_prior = ekf_.phase();
  ekf_.correct(measurement_.residual_deg(), measurement_.slope_deg_per_rad(), measurement_.filter_precision());
  if (cfg_.clamp_omega) ekf_.clamp_omega(omega_lo_, omega_hi_);
  res.accepted = true;
  history_.set_latest_phase(ekf_.phase());
  // (6) Lost lock: a speed outside the training's range re-acquires phase and speed.
  if (cfg_.relock && !res.initialised && relock(t_s, y)) res.initialised = res.relocked = true;
  // (7) Noise: the change detector's long run, the adapted R, the forecast's own noise.
  change_.follow(dt);
  measurement_.adapt_noise(y, dt);
  if (cfg_.forecast_r_s > 0.0 && dt > 0.0 && !res.initialised) update_forecast_noise(phi_prior, dt);
  if (dt > 0.0) carry_.note_interval(dt);
  // (8) M-step: the style and the offsets (eq. 13-16, 25-28).
  if (cfg_.adapt) m_step(y, u);
  // (9) The person's own cycle and the carried residual, then the hold fallback.
  if (cfg_.carry.enabled || cfg_.cycle_memory.enabled) update_residual(y, dt);
  if (cfg_.hold.enabled) arbitrate(t_s, dt, y);
  return res;
}

double Estimator::linearise(const Eigen::Ref<const Eigen::VectorXd>& y, double info) {
  const FrameLevel level = measurement_.linearise(y, *table_, ekf_.phase(), ekf_.covariance()(1, 1), em_.style(),
                                                  em_.offset(), info);
  change_.observe(level.change_abs_z);
  return level.median_abs_z;
}

void Estimator::initialise(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y, int recent) {
  start_track(t_s, acquisition_.search(history_, search_model(), t_s, y, recent));
}

void Estimator::start_track(double t_s, const Lock& lock) {
  const double sd_omega = acquisition_.omega_spread(), sd_phi = Acquisition::phase_spread();
  ekf_.reset(lock.omega_rad_s, lock.phase_rad, Eigen::Vector2d(sd_omega * sd_omega, sd_phi * sd_phi).asDiagonal());
  initialised_ = true;
  t_init_ = t_s;
  if (history_.size() > 0 && history_.time_s(1) == t_s) history_.set_latest_phase(lock.phase_rad);  // the new track's
  carry_.restart();  // residuals from before are not this track's
  memory_.clear();
  change_.restart();
  acquisition_.restart();
  rejected_run_ = 0;
}

bool Estimator::relock(double t_s, const Eigen::Ref<const Eigen::VectorXd>& y) {
  if (!acquisition_.lock_lost(t_s, ekf_.omega(), history_.size())) return false;
  const TrackNow track{ekf_.phase(), ekf_.omega(), t_init_, hold_.still_since_s()};
  const std::optional<Lock> lock = acquisition_.relock(history_, search_model(), t_s, y, track);
  if (!lock) return false;
  // Relocks that keep failing on a track that had been going (a person who stood still
  // and walks on): the style and offsets learned meanwhile are the stand's, so start
  // them afresh, as a detected change does. Not in a stream's first seconds, where a few
  // relocks are the normal search and what was learned helps.
  if (stability_.unstable(t_) && t_s - t_start_ > LockStability::kWindowS) forget_the_person();
  start_track(t_s, *lock);
  stability_.note(t_s);
  return true;
}

void Estimator::update_forecast_noise(double phi_prior, double dt) {
  // What the forecast would have said for this frame: the memory-pulled pose, moved
  // towards the held pose as the forecast is, at the predicted phase with the state before
  // this frame (which is in neither the style nor the memory yet). The carry is left out
  // here and accounted per step in forecast().
  const bool holding = cfg_.hold.enabled && hold_.weight() > 0.0f;
  forecast_noise_.update(dt, measurement_.seen(), measurement_.observed_deg(), measurement_.pose_deg().data(),
                         memory_.cell(phi_prior),
                         hold_.latest_frame(),  // the frame before this one
                         holding ? hold_.weight() : 0.0f);
}

void Estimator::update_residual(const Eigen::Ref<const Eigen::VectorXd>& frame, double dt) {
  // A channel the robust weights have all but discarded (|z| beyond the gate: a flipped
  // or wrapped angle, a marker swap) is left out here too, as if unobserved: the carry
  // would add its jump to the next forecasts, and the memory would keep it for cycles.
  const auto& z = measurement_.normalised();
  inlier_ = (frame.array().isFinite() && z.array().abs() <= cfg_.gate_level).select(frame, kNaN);
  const Eigen::VectorXd& y = inlier_;
  // The M-step left M(phi) w at the posterior phase and its new style; else compute it.
  if (!cfg_.adapt) {
    table_->basis(ekf_.phase(), M_);
    style_mean(D_, J_, M_.data(), em_.style().data(), mw_.data());
  }
  const Eigen::VectorXd& mw = cfg_.adapt ? em_.style_pose() : mw_;
  const Eigen::VectorXd& b = em_.offset();
  auto e = carry_.next_residual();
  e = y.array().isFinite().select((y - mw - b).cast<float>().array(), 0.0f);
  if (cfg_.cycle_memory.enabled) {
    // The carry works on what the memory-pulled pose did not predict, read before this
    // frame goes in (else a young bin would explain the frame by itself).
    const CycleCell cell = memory_.cell(ekf_.phase());
    for (int d = 0; d < D_; ++d) pulled_f_(d) = cell.pull(d, static_cast<float>(mw(d) + b(d)));
    memory_.add(ekf_.phase(), ekf_.omega(), dt, t_, y);
    e = y.array().isFinite().select(y.cast<float>() - pulled_f_, e);
  }
  if (cfg_.carry.enabled) carry_.commit(dt);
}

void Estimator::arbitrate(double t_s, double dt, const Eigen::Ref<const Eigen::VectorXd>& y) {
  hold_.score(t_s, dt, y);
  // Predict t + h from the state just updated (as the forecast's step at h would).
  const double phi = ekf_.phase() + ekf_.omega() * HoldFallback::kScoreS;
  table_->mean(phi, em_.style(), mu_, dmu_);
  const CycleCell cell = memory_.cell(phi);
  float* predicted = hold_.prediction();
  const Eigen::VectorXd& b = em_.offset();
  for (int d = 0; d < D_; ++d) {
    const auto p = static_cast<float>(mu_(d) + b(d));
    predicted[d] = cfg_.cycle_memory.enabled ? cell.pull(d, p) : p;
  }
  hold_.remember(t_s, y);
}

}  // namespace phasecast
