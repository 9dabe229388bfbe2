#include "phasecast/estimator/root_tracker.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

void RootForecast::resize(int steps) {
  if (heading_rad.size() == steps) return;
  position_m.resize(3, steps);
  heading_rad.resize(steps);
  position_sd_m.resize(steps);
  heading_sd_rad.resize(steps);
  height_sd_m.resize(steps);
  channels.resize(kRootMotionChannels, steps);
}

namespace {

constexpr int kForward = 0, kLateral = 1, kYawRate = 2, kHeight = 3;  // root_motion_channels() order
constexpr double kMinWindowS = 0.1;  // (2) over less than this is a frame's jitter, not a mean
constexpr double kWholeCycle = 0.95;  // a window this share of the period, or more, is the whole cycle
constexpr double kMaxGain = 2.0;
// (2) the turn: between the chords of the last cycle and of the cycle this share of one
// before it. Each spans a whole cycle (no sway in it). On a 1 s cycle, half a cycle
// follows a corner 0.25 s behind the pelvis's heading, a whole one 0.75 s behind.
constexpr double kTurnLag = 0.5;
constexpr double kMinTravelMS = 0.3;  // (2) slower over a cycle, its chord has no direction (a slow walk: 0.8 m/s)
constexpr double kSwingGate = 2.0;  // (4) a heading's deviation within +-2 rms of the swing's is a swing
constexpr double kMinHindcast = 0.4;  // (5) over this share of H, scaled up, in a stream's first second
// (5): E|e| = sd sqrt(2 / pi) for a normal error. The misses have heavier tails than a
// normal's, whose root mean square would state a std that +-2 of covers 99 % of them.
const double kAbsPerSd = std::sqrt(2.0 / std::numbers::pi);     // (6): a person swings at most twice as the model says

const RootModel& root_of(const Model& model) {
  if (!model.root_motion) throw Error("RootTracker: the model has no root motion (retrain it from trials with a skeleton)");
  return *model.root_motion;
}

using Channels = Eigen::Matrix<double, kRootMotionChannels, 1>;

}  // namespace

RootTracker::RootTracker(std::shared_ptr<const Model> model, const RootTrackerConfig& config)
    : model_(std::move(model)),
      root_(root_of(*model_)),
      up_(static_cast<int>(root_.frame.up)),
      floor_a_((up_ + 1) % 3),
      floor_b_((up_ + 2) % 3),
      cfg_(config),
      base_means_(RootModel::kBases, kRootMotionChannels),
      mean_(kRootMotionChannels),
      swing_(kRootMotionChannels) {
  if (!(cfg_.offset_time_s > 0.0) || !(cfg_.hindcast_s > 0.0) || !(cfg_.max_gap_s > 0.0))
    throw Error(fmt::format("RootTracker: offset_time_s, hindcast_s and max_gap_s must be > 0, got {}, {} and {}",
                            cfg_.offset_time_s, cfg_.hindcast_s, cfg_.max_gap_s));
  for (int b = 0; b < RootModel::kBases; ++b) base_means_.row(b) = root_.bases[static_cast<size_t>(b)].colwise().mean();
  if (model_->omega_min > 0.0 && model_->omega_min <= model_->omega_max)  // the training trials' (a model file's always)
    swing_omega_lo_ = model_->omega_min, swing_omega_hi_ = model_->omega_max;
  // The prior of (6): the model's swing power over the cycle at the training's mean cadence.
  swing_power_.setZero(kRootMotionChannels);
  const int C = root_.phases();
  const double omega = 0.5 * (model_->omega_min + model_->omega_max);
  for (int c = 0; c < C; ++c) {
    swing(2.0 * std::numbers::pi * c / C, omega, swing_);
    swing_power_ += swing_.array().square().matrix() / C;
  }
  reset();
}

void RootTracker::reset() {
  head_ = count_ = 0;
  seen_ = hindcasts_ = 0;
  mean_.setZero();
  cycle_ok_ = false;
  swing_xy_ = swing_xx_ = swing_power_;  // (6): gain 1 until the person shows their own
  gain_.setOnes(kRootMotionChannels);
  skill_.fill(SwingSkill{});
  // (5) before any hindcast: the model's frame noise as an error that persists over H.
  const double H = cfg_.hindcast_s;
  floor_abs_ = kAbsPerSd * std::sqrt(0.5 * (root_.noise_var(kForward) + root_.noise_var(kLateral))) * H;
  heading_abs_ = kAbsPerSd * std::sqrt(root_.noise_var(kYawRate)) * kRadPerDeg * H;
  height_abs_ = kAbsPerSd * std::sqrt(root_.noise_var(kHeight));
}

Eigen::Matrix<double, kRootMotionChannels, 1> RootTracker::mean_at(double omega) const {
  return (base_means_.row(0) + omega * base_means_.row(1) + omega * omega * base_means_.row(2)).transpose();
}

void RootTracker::swing(double phi, double omega, Eigen::Ref<Eigen::VectorXd> out) const {
  // r is quadratic in the cadence, fitted over the training's: beyond their range it is
  // extrapolated, and a run's bob at a cadence above every run trained on doubled.
  omega = std::clamp(omega, swing_omega_lo_, swing_omega_hi_);
  root_.mean(phi, omega, out);
  out -= mean_at(omega);
}

Eigen::VectorXd RootTracker::offsets() const {
  Eigen::VectorXd out = Eigen::VectorXd::Zero(kRootMotionChannels);
  if (seen_ == 0) return out;
  const Channels model_mean = mean_at(cycle_omega_);
  if (cycle_ok_) {
    out(kForward) = cycle_.forward_m_s - model_mean(kForward);
    out(kLateral) = cycle_.lateral_m_s - model_mean(kLateral);
    out(kYawRate) = cycle_.turn_rad_s / kRadPerDeg - model_mean(kYawRate);
  }
  out.tail<3>() = mean_.tail<3>() - model_mean.tail<3>();
  return out;
}

int RootTracker::back_to(double t_s) const {
  int lo = 0, hi = count_ - 1;  // sample(back).t_s decreases with back
  if (sample(hi).t_s > t_s) return hi;
  while (lo < hi) {
    const int mid = (lo + hi) / 2;
    if (sample(mid).t_s <= t_s) hi = mid;
    else lo = mid + 1;
  }
  return lo;
}

bool RootTracker::cycle_means(int end, double omega, CycleMeans& out) const {
  if (count_ - end < 2) return false;
  const Sample& last = sample(end);
  const double period = omega > 0.0 ? 2.0 * std::numbers::pi / omega : 1e9;
  const double window = std::min(period, last.t_s - sample(count_ - 1).t_s);
  if (window < kMinWindowS) return false;
  const Sample& first = sample(back_to(last.t_s - window));
  const double span = last.t_s - first.t_s;
  if (!(span > 0.0)) return false;
  const Channels swung = (last.swing_integral - first.swing_integral) / span;  // S / W
  // The mean heading's forward axis is (cos, sin) on the floor's (a, b) axes; left is u x forward.
  const double psi = 0.5 * (last.heading_rad + first.heading_rad), c = std::cos(psi), s = std::sin(psi);
  const Eigen::Vector3d travelled = (last.position_m - first.position_m) / span;
  // The speed over the last step (half a cycle): it swings once a step, so a step's mean
  // has none of the swing, and lags an accelerating person by P / 4 where a cycle's lags
  // by P / 2. The sway swings once a cycle: the lateral mean takes the whole window.
  const Sample& step_start = sample(back_to(last.t_s - std::max(kMinWindowS, std::min(0.5 * period, window))));
  const double step_span = last.t_s - step_start.t_s;  // >= kMinWindowS: the window holds a sample that old
  const Eigen::Vector3d stepped = (last.position_m - step_start.position_m) / step_span;
  const double step_swung = (last.swing_integral(kForward) - step_start.swing_integral(kForward)) / step_span;
  out.forward_m_s = c * stepped(floor_a_) + s * stepped(floor_b_) - skill_[kForward].beta * step_swung;
  out.lateral_m_s = -s * travelled(floor_a_) + c * travelled(floor_b_) - skill_[kLateral].beta * swung(kLateral);
  out.turn_rad_s = turn_rate(end, period);
  out.heading_rad = psi;
  out.average_heading_rad = (last.heading_integral - first.heading_integral) / span;
  out.time_s = 0.5 * (last.t_s + first.t_s);
  return true;
}

double RootTracker::deviation(const CycleMeans& cycle, const Sample& at) {
  return at.heading_rad - (cycle.average_heading_rad + cycle.turn_rad_s * (at.t_s - cycle.time_s));
}

double RootTracker::kept_deviation(double d) const {
  // A deviation beyond twice the swing's root mean square is a turn begun, which the
  // chords see a cycle later: held whole.
  const SwingSkill& yaw = skill_[kYawRate];
  const double reach = kSwingGate * std::sqrt(yaw.uu);
  const double swing = std::clamp(d, -reach, reach);
  return yaw.rho * swing + (d - swing);
}

double RootTracker::turn_rate(int end, double period) const {
  // The travel's turn: how the chord of the last cycle turned from the chord of the cycle
  // kTurnLag before. A whole cycle's chord has no sway in it. The pelvis's heading a cycle
  // apart does: its yaw swings widest of the root's channels, and a runner's pelvis is
  // not periodic to the degree in a cycle's time.
  const Sample& last = sample(end);
  const Sample& first = sample(back_to(last.t_s - period));
  const Sample& last_before = sample(back_to(last.t_s - kTurnLag * period));
  const Sample& first_before = sample(back_to(last_before.t_s - period));
  const double span = last.t_s - first.t_s, span_before = last_before.t_s - first_before.t_s;
  if (!(span >= kWholeCycle * period)) return 0.0;  // less than a cycle: no turn known yet
  const Eigen::Vector3d chord = last.position_m - first.position_m;
  const Eigen::Vector3d chord_before = last_before.position_m - first_before.position_m;
  // Turning on the spot: the chord has no direction, and the heading's change is the turn.
  if (std::hypot(chord(floor_a_), chord(floor_b_)) < kMinTravelMS * span) return (last.heading_rad - first.heading_rad) / span;
  if (!(span_before >= kWholeCycle * period) || std::hypot(chord_before(floor_a_), chord_before(floor_b_)) < kMinTravelMS * span_before)
    return 0.0;  // less than 1 + kTurnLag cycles of travel seen
  const double turned = std::atan2(chord(floor_b_), chord(floor_a_)) - std::atan2(chord_before(floor_b_), chord_before(floor_a_));
  return std::remainder(turned, 2.0 * std::numbers::pi) / (last.t_s - last_before.t_s);
}

void RootTracker::hindcast(double omega, double a) {
  const double H = cfg_.hindcast_s;
  const Sample& now = latest();
  // From H before, or as long before as leaves the forecast then a window of history.
  const int from = back_to(std::max(now.t_s - H, sample(count_ - 1).t_s + kMinWindowS));
  const Sample& then = sample(from);
  const double h = now.t_s - then.t_s;
  CycleMeans before;
  if (h < kMinHindcast * H || !cycle_means(from, omega, before)) return;
  // What (4) said from `then`: the means and the swing the person showed since, along the
  // travel heading (the chord of its turn).
  const Channels swung = now.swing_integral - then.swing_integral;
  const double travel = before.heading_rad + before.turn_rad_s * (then.t_s - before.time_s + 0.5 * h);
  const Eigen::Vector3d moved = now.position_m - then.position_m;
  // (7): each channel's swing x against what the means leave of the motion, y.
  // The heading's y is its deviation now from the average carried on, u the one then.
  Channels u = Channels::Zero(), x = Channels::Zero(), y = Channels::Zero();
  x(kForward) = swung(kForward), x(kLateral) = swung(kLateral), x(kYawRate) = swung(kYawRate) * kRadPerDeg;
  y(kForward) = std::cos(travel) * moved(floor_a_) + std::sin(travel) * moved(floor_b_) - before.forward_m_s * h;
  y(kLateral) = -std::sin(travel) * moved(floor_a_) + std::cos(travel) * moved(floor_b_) - before.lateral_m_s * h;
  u(kYawRate) = deviation(before, then);
  y(kYawRate) = now.heading_rad - then.heading_rad + u(kYawRate) - before.turn_rad_s * h;
  Channels miss = Channels::Zero();
  for (int k = kForward; k <= kYawRate; ++k) miss(k) = y(k) - skill_[static_cast<size_t>(k)].beta * x(k);
  miss(kYawRate) -= kept_deviation(u(kYawRate));
  const double b = std::max(a, 1.0 / static_cast<double>(++hindcasts_ + 1));  // the prior counts as one
  for (int k = kForward; k <= kYawRate; ++k) skill_[static_cast<size_t>(k)].follow(u(k), x(k), y(k), b, hindcasts_ == 1);
  const double height_miss = now.position_m(up_) - then.position_m(up_) - (now.swing_height - then.swing_height);
  floor_abs_ += b * (0.5 * (std::abs(miss(kForward)) + std::abs(miss(kLateral))) * H / h - floor_abs_);
  heading_abs_ += b * (std::abs(miss(kYawRate)) * H / h - heading_abs_);
  height_abs_ += b * (std::abs(height_miss) - height_abs_);
}

void RootTracker::SwingSkill::follow(double u, double x, double y, double b, bool first) {
  if (first) uu = u * u, xx = x * x, ux = uy = xy = 0.0;  // the prior: rho = beta = 0, counting as the first
  uu += b * (u * u - uu), ux += b * (u * x - ux), xx += b * (x * x - xx);
  uy += b * (u * y - uy), xy += b * (x * y - xy);
  // The least squares on the box [0, 1]^2: the free minimum if it is inside, else the
  // best of each edge's own minimum (the loss less its constant y y).
  const auto loss = [&](double r, double be) { return r * r * uu + 2 * r * be * ux + be * be * xx - 2 * r * uy - 2 * be * xy; };
  const auto best_beta = [&](double r) { return xx > 0.0 ? std::clamp((xy - r * ux) / xx, 0.0, 1.0) : 0.0; };
  const auto best_rho = [&](double be) { return uu > 0.0 ? std::clamp((uy - be * ux) / uu, 0.0, 1.0) : 0.0; };
  const double det = uu * xx - ux * ux;
  if (det > 0.0) {
    rho = (uy * xx - xy * ux) / det, beta = (xy * uu - uy * ux) / det;
    if (rho >= 0.0 && rho <= 1.0 && beta >= 0.0 && beta <= 1.0) return;
  }
  double best = std::numeric_limits<double>::infinity();
  for (const double edge : {0.0, 1.0}) {
    for (const auto& [r, be] : {std::pair{edge, best_beta(edge)}, std::pair{best_rho(edge), edge}})
      if (const double l = loss(r, be); l < best) best = l, rho = r, beta = be;
  }
}

void RootTracker::weigh(const Channels& base, Channels& c) const {
  for (int k = kForward; k <= kYawRate; ++k) c(k) = base(k) + skill_[static_cast<size_t>(k)].beta * (c(k) - base(k));
}

void RootTracker::follow_gains(const Eigen::Ref<const Eigen::VectorXd>& step, double a) {
  if (!cycle_ok_) return;
  Channels person = Channels::Zero();
  person(kForward) = cycle_.forward_m_s;
  person(kLateral) = cycle_.lateral_m_s;
  person(kYawRate) = cycle_.turn_rad_s / kRadPerDeg;
  person.tail<3>() = mean_.tail<3>();
  const Channels shown = step - person;  // the person's own swing this frame
  swing_xy_ += a * (swing_.cwiseProduct(shown) - swing_xy_);
  swing_xx_ += a * (swing_.cwiseProduct(swing_) - swing_xx_);
  for (int k = 0; k < kRootMotionChannels; ++k)
    gain_(k) = swing_xx_(k) > 0.0 ? std::clamp(swing_xy_(k) / swing_xx_(k), 0.0, kMaxGain) : 1.0;
}

void RootTracker::observe(double t_s, const RootPose& pose, double phi, double omega) {
  const double psi = root_heading_rad(root_.frame, pose.orientation);
  double dt = count_ > 0 ? t_s - latest().t_s : 0.0;
  const bool jumped = count_ > 0 && (pose.position_m - latest().position_m).norm() > cfg_.max_speed_m_s * dt;
  if (count_ > 0 && (!(dt > 0.0 && dt <= cfg_.max_gap_s) || jumped)) count_ = 0, dt = 0.0;  // (1) afresh
  const double unwrapped = count_ > 0 ? latest().heading_rad + std::remainder(psi - latest().heading_rad, 2.0 * std::numbers::pi) : psi;
  head_ = (head_ + 1) % kHistory;
  if (ring_.empty()) ring_.resize(kHistory);  // once, at the stream's first pose: a stream without any costs nothing
  ring_[static_cast<size_t>(head_)] = Sample{t_s, pose.position_m, unwrapped, 0.0, Channels::Zero()};
  count_ = std::min(count_ + 1, kHistory);
  // (3) height, pitch and roll of this pose (root_motion.h (5)-(6)) less the model's swing.
  Channels c;
  if (count_ > 1)
    root_motion_step(root_.frame, sample(1).position_m, previous_orientation_, pose.position_m, pose.orientation, dt, c);
  else
    root_motion_step(root_.frame, pose.position_m, pose.orientation, pose.position_m, pose.orientation, 1.0, c);
  previous_orientation_ = pose.orientation;
  swing(phi, omega, swing_);
  Sample& now = ring_[static_cast<size_t>(head_)];
  const Channels swung = swing_.cwiseProduct(gain_);
  now.swing_height = swung(kHeight);
  if (count_ > 1) now.swing_integral = sample(1).swing_integral + 0.5 * dt * (last_swing_ + swung);
  if (count_ > 1) now.heading_integral = sample(1).heading_integral + 0.5 * dt * (sample(1).heading_rad + unwrapped);
  last_swing_ = swung;
  const double a = std::min(1.0, dt / cfg_.offset_time_s), first = 1.0 / static_cast<double>(++seen_);
  cycle_omega_ = omega;
  cycle_ok_ = cycle_means(0, omega, cycle_);  // (2), once for this pose
  follow_gains(c, a);  // (6), on the model's own swing
  for (int k = kHeight; k < kRootMotionChannels; ++k) mean_(k) += std::max(a, first) * (c(k) - swung(k) - mean_(k));
  hindcast(omega, a);  // (5)
}

void RootTracker::forecast(double phi, double omega, int steps, double dt_s, RootForecast& out) const {
  out.resize(steps);
  const bool posed = has_pose();
  Eigen::Vector3d x = posed ? latest().position_m : Eigen::Vector3d::Zero();
  double psi = posed ? std::remainder(latest().heading_rad, 2.0 * std::numbers::pi) : 0.0;
  // The person's means (2)-(3), or the model's at this cadence where there are none yet.
  Channels base = mean_at(omega);
  // The direction of travel: the cycle's mean heading carried on at its turn rate (the
  // heading psi itself swings with the pelvis; the travel does not). (2) as the latest
  // pose left it, unless asked at another cadence.
  // The heading to come starts from the cycle's average carried on, plus what (7) keeps of
  // the pelvis's deviation from it now.
  double travel = psi, travel_rate = 0.0, psi_start = psi;
  CycleMeans cycle = cycle_;
  const bool cycled = posed && (omega == cycle_omega_ ? cycle_ok_ : cycle_means(0, omega, cycle));
  if (cycled) {
    base(kForward) = cycle.forward_m_s;
    base(kLateral) = cycle.lateral_m_s;
    base(kYawRate) = cycle.turn_rad_s / kRadPerDeg;
    travel = cycle.heading_rad + cycle.turn_rad_s * (latest().t_s - cycle.time_s);
    travel_rate = cycle.turn_rad_s;
    const double d = deviation(cycle, latest());
    psi_start += kept_deviation(d) - d;
  }
  if (seen_ > 0) base.tail<3>() = mean_.tail<3>();
  // The height from the latest pose's (a person's height above the floor is known to the
  // millimetre now, and only its swing is to come).
  if (posed) base(kHeight) = latest().position_m(up_) - latest().swing_height;
  const double floor_sd_per_s = floor_abs_ / kAbsPerSd / cfg_.hindcast_s;  // (5), per axis
  const double heading_sd_per_s = heading_abs_ / kAbsPerSd / cfg_.hindcast_s;
  // Integrated at the model's frame rate whatever the published step, so that the path
  // at a step does not depend on how many steps are published.
  const int sub = std::max(1, static_cast<int>(std::lround(dt_s * model_->rate_hz)));
  const double h = dt_s / sub;
  Channels r;
  swing(phi, omega, r);  // step 0: the frame's own time
  out.now_channels = r.cwiseProduct(gain_) + base;
  weigh(base, out.now_channels);
  out.now_position_m = x;
  if (!posed) out.now_position_m(up_) = out.now_channels(kHeight);
  out.now_heading_rad = psi;
  psi = psi_start;
  // Trapezoids: the rates at each substep's end alone would put the swing half a substep late.
  Channels before = out.now_channels;  // the rates at the substep's start
  for (int k = 1; k <= steps; ++k) {
    for (int i = 1; i <= sub; ++i) {
      swing(phi + omega * ((k - 1) * sub + i) * h, omega, r);  // (4)
      r = r.cwiseProduct(gain_) + base;
      weigh(base, r);  // (7)
      const Channels rate = 0.5 * (before + r);
      before = r;
      psi += rate(kYawRate) * kRadPerDeg * h;
      travel += posed ? travel_rate * h : rate(kYawRate) * kRadPerDeg * h;
      // H(travel) [v_f, v_l]: forward is (cos, sin) on the floor's (a, b) axes, left is u x forward.
      const double sf = std::sin(travel), cf = std::cos(travel);
      x(floor_a_) += (cf * rate(kForward) - sf * rate(kLateral)) * h;
      x(floor_b_) += (sf * rate(kForward) + cf * rate(kLateral)) * h;
    }
    out.channels.col(k - 1) = r;
    x(up_) = r(kHeight);
    out.position_m.col(k - 1) = x;
    out.heading_rad(k - 1) = psi;
    out.position_sd_m(k - 1) = floor_sd_per_s * k * dt_s;  // (5)
    out.heading_sd_rad(k - 1) = heading_sd_per_s * k * dt_s;
    out.height_sd_m(k - 1) = height_abs_ / kAbsPerSd;
  }
}

}  // namespace phasecast
