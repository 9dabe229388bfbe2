#include "phasecast/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "evaluation_body.h"
#include "phasecast/alignment.h"
#include "phasecast/basis.h"
#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "phasecast/offline.h"

namespace phasecast {

void ErrorTable::resize(int steps, int all, int body) {
  sse_all = Eigen::VectorXd::Zero(steps);
  sse_body = Eigen::VectorXd::Zero(steps);
  count = Eigen::VectorXd::Zero(steps);
  frames = 0;
  channels_all = all;
  channels_body = body;
}

void ErrorTable::add(const ErrorTable& o) {
  if (o.steps() > steps()) {
    ErrorTable grown;
    grown.resize(o.steps(), o.channels_all, o.channels_body);
    grown.sse_all.head(steps()) = sse_all;
    grown.sse_body.head(steps()) = sse_body;
    grown.count.head(steps()) = count;
    grown.frames = frames;
    *this = grown;
  }
  sse_all.head(o.steps()) += o.sse_all;
  sse_body.head(o.steps()) += o.sse_body;
  count.head(o.steps()) += o.count;
  frames += o.frames;
}

double ErrorTable::rmse_all(int step) const { return std::sqrt(sse_all(step - 1) / (count(step - 1) * channels_all)); }
double ErrorTable::rmse_body(int step) const {
  return std::sqrt(sse_body(step - 1) / (count(step - 1) * channels_body));
}
double ErrorTable::mean_rmse_all() const { return std::sqrt(sse_all.sum() / (count.sum() * channels_all)); }
double ErrorTable::mean_rmse_body() const { return std::sqrt(sse_body.sum() / (count.sum() * channels_body)); }


std::string too_short_to_score(const Model& model, const Eigen::MatrixXd& frames, double horizon_s) {
  const double duration_s = static_cast<double>(frames.rows()) / model.rate_hz;
  const PeriodEstimate period = frames.rows() > 8 ? estimate_period(frames, model.rate_hz) : PeriodEstimate{};
  const double cycle_s = period.periodic ? period.period_frames / model.rate_hz : kTwoPi / model.omega_min;
  if (duration_s >= cycle_s + horizon_s) return {};
  char why[160];
  std::snprintf(why, sizeof why, "%.2f s is shorter than a cycle (%.2f s%s) and the %.2f s horizon", duration_s, cycle_s,
                period.periodic ? "" : ", the model's slowest", horizon_s);
  return why;
}

std::vector<bool> body_channel_mask(const std::vector<std::string>& channels) {
  std::vector<bool> body;
  for (const auto& c : channels) {
    const std::string bone = c.substr(0, c.find('.'));
    const bool extremity = bone.find("hand") != std::string::npos || bone.find("finger") != std::string::npos ||
                           bone.find("thumb") != std::string::npos;
    body.push_back(!extremity);
  }
  return body;
}

namespace {

/// Accumulates one predictor's errors for one forecast into a table.
struct Scorer {
  const std::vector<bool>& body;
  template <typename Prediction>
  double add(ErrorTable& table, const Eigen::MatrixXd& truth_rows, Eigen::Index t, int steps, Prediction&& predict) {
    double last = 0.0;
    for (int k = 1; k <= steps; ++k) {
      double all = 0.0, sub = 0.0;
      for (Eigen::Index d = 0; d < truth_rows.cols(); ++d) {
        const double e = predict(k, d) - truth_rows(t + k, d);
        all += e * e;
        if (body[static_cast<size_t>(d)]) sub += e * e;
      }
      table.sse_all(k - 1) += all;
      table.sse_body(k - 1) += sub;
      table.count(k - 1) += 1;
      if (k == steps) last = std::sqrt(all / static_cast<double>(truth_rows.cols()));
    }
    table.frames += 1;
    return last;
  }
};

double convergence_time(const SegmentResult& s, double segment_start_s) {
  if (s.horizon_rmse.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::vector<double> sorted = s.horizon_rmse;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  const double threshold = 1.25 * sorted[sorted.size() / 2];
  size_t first = s.horizon_rmse.size();
  while (first > 0 && s.horizon_rmse[first - 1] < threshold) --first;
  if (first == s.horizon_rmse.size()) return std::numeric_limits<double>::quiet_NaN();
  return s.t_s[first] - segment_start_s;
}

/// result.overall: every segment's scored frames pooled.
void pool_overall(EvalResult& result) {
  SegmentResult& all = result.overall;
  all.name = "overall";
  for (const auto& s : result.segments) {
    all.frames += s.frames;
    all.scored += s.scored;
    all.model.add(s.model);
    for (const auto& [k, v] : s.baselines) all.baselines[k].add(v);
    for (const auto& [k, v] : s.bounds) all.bounds[k].add(v);
    for (const auto& [k, v] : s.mpjpe) all.mpjpe[k].add(v);
    all.mpjpe_joints = s.mpjpe_joints;
    for (const auto& [k, v] : s.body) all.body[k].add(v);
    if (!s.body_joints.empty()) all.body_joints = s.body_joints, all.body_scored = s.body_scored;
    if (all.channel_sse.size() == 0) all.channel_sse = Eigen::VectorXd::Zero(s.channel_sse.size());
    if (s.channel_sse.size() == all.channel_sse.size()) all.channel_sse += s.channel_sse;  // (empty offline)
    all.covered += s.covered;
    all.counted += s.counted;
  }
  all.coverage_2std = all.counted > 0 ? all.covered / all.counted : 0.0;
  all.convergence_s = std::numeric_limits<double>::quiet_NaN();
}

/// A segment's mean cycle: per channel, the mean of its frames in each of B phase bins
/// (at the filter's phases), read by linear interpolation between bin centres. A bin no
/// frame fell in takes the nearest filled one's values. Frames can be taken out and put
/// back (exclude), so the mean of the other cycles follows a moving window in one pass.
class MeanCycle {
 public:
  MeanCycle(const Eigen::MatrixXd& frames, const std::vector<double>& phase, int bins)
      : frames_(frames),
        phase_(phase),
        bins_(bins),
        sum_(Eigen::MatrixXd::Zero(bins, frames.cols())),
        count_(Eigen::MatrixXd::Zero(bins, frames.cols())) {
    for (Eigen::Index t = 0; t < frames.rows(); ++t) add(t, 1.0);
    refresh();
  }
  /// The mean without frames [lo, hi) (the window excluded before is put back first).
  void exclude(Eigen::Index lo, Eigen::Index hi) {
    for (Eigen::Index t = lo_; t < hi_; ++t) add(t, 1.0);
    for (Eigen::Index t = lo; t < hi; ++t) add(t, -1.0);
    lo_ = lo;
    hi_ = hi;
    refresh();
  }
  /// Degrees, channel d at phase phi (rad, any value).
  double at(double phi, Eigen::Index d) const {
    const double u = position(phi) - 0.5;  // bin b's centre is at b + 0.5
    const double f = std::floor(u), a = u - f;
    const int b0 = ((static_cast<int>(f) % bins_) + bins_) % bins_, b1 = (b0 + 1) % bins_;
    return (1.0 - a) * mean_(b0, d) + a * mean_(b1, d);
  }

 private:
  double position(double phi) const { return wrap_phase(phi) / (kTwoPi) * bins_; }
  void add(Eigen::Index t, double sign) {
    const double phi = phase_[static_cast<size_t>(t)];
    if (!std::isfinite(phi)) return;
    const int b = std::min(bins_ - 1, static_cast<int>(position(phi)));
    for (Eigen::Index d = 0; d < frames_.cols(); ++d)
      if (std::isfinite(frames_(t, d))) {
        sum_(b, d) += sign * frames_(t, d);
        count_(b, d) += sign;  // whole numbers: exact
      }
  }
  void refresh() {
    mean_ = Eigen::MatrixXd::Constant(bins_, frames_.cols(), std::numeric_limits<double>::quiet_NaN());
    for (Eigen::Index d = 0; d < frames_.cols(); ++d)
      for (int b = 0; b < bins_; ++b)
        for (int off = 0; off <= bins_ / 2; ++off) {  // the nearest filled bin, either side
          const int lo = ((b - off) % bins_ + bins_) % bins_, hi = (b + off) % bins_;
          const int src = count_(lo, d) > 0 ? lo : count_(hi, d) > 0 ? hi : -1;
          if (src >= 0) {
            mean_(b, d) = sum_(src, d) / count_(src, d);
            break;
          }
        }
  }
  const Eigen::MatrixXd& frames_;
  const std::vector<double>& phase_;
  int bins_;
  Eigen::MatrixXd sum_, count_;   // bins x D: of the frames in, degrees and frames
  Eigen::Index lo_ = 0, hi_ = 0;  // the frames taken out
  Eigen::MatrixXd mean_;          // bins x D, degrees
};

/// Per frame, the frames [lo, hi) whose phase lies within half a cycle of its own (the
/// phase unwrapped along the segment; frames before the filter started are never in).
std::vector<std::pair<Eigen::Index, Eigen::Index>> own_cycles(const std::vector<double>& phase) {
  const auto T = static_cast<Eigen::Index>(phase.size());
  std::vector<double> u(phase.size(), std::numeric_limits<double>::quiet_NaN());
  double prev = std::numeric_limits<double>::quiet_NaN();
  for (size_t t = 0; t < phase.size(); ++t) {
    if (!std::isfinite(phase[t])) continue;
    u[t] = std::isfinite(prev) ? prev + std::remainder(phase[t] - prev, kTwoPi) : phase[t];
    prev = u[t];
  }
  std::vector<std::pair<Eigen::Index, Eigen::Index>> own(phase.size(), {0, 0});
  for (Eigen::Index t = 0; t < T; ++t) {
    const double c = u[static_cast<size_t>(t)];
    if (!std::isfinite(c)) continue;
    Eigen::Index lo = t, hi = t + 1;
    while (lo > 0 && std::abs(u[static_cast<size_t>(lo - 1)] - c) < std::numbers::pi) --lo;
    while (hi < T && std::abs(u[static_cast<size_t>(hi)] - c) < std::numbers::pi) ++hi;
    own[static_cast<size_t>(t)] = {lo, hi};
  }
  return own;
}

}  // namespace

namespace {

const char* const kBaselines[] = {"zero_velocity", "constant_velocity", "average_model"};
const char* const kBounds[] = {"own_cycle_reached_phase", "own_cycle_forecast_phase", "own_other_cycles_reached_phase"};

/// The "average model" baseline: the style fixed at the training mean, no M-step, nothing
/// learned about the person.
EstimatorConfig average_model_config(const EstimatorConfig& config) {
  EstimatorConfig fixed = config;
  fixed.adapt = false;
  fixed.em.offsets = false;
  fixed.cycle_memory.enabled = false;  // learns the person too
  fixed.hold.enabled = false;          // a baseline of its own (zero velocity)
  fixed.unseen_shrink = 0.0;           // with no memory every phase is unseen: a blend with zero velocity
  return fixed;
}

/// One on-line run: the segments back to back at the model's rate (Y, the truth), both
/// estimators, and what scoring a frame needs.
struct OnlineRun {
  OnlineRun(const std::shared_ptr<const Model>& model, const std::vector<Segment>& segments,
            const EstimatorConfig& config, const EvalOptions& opt);

  const Model& model;
  const EvalOptions& opt;
  int D, N;                   // channels; forecast steps
  double rate, dt;            // the model's rate and step
  bool fed;                   // frames fed at opt.stream_rate_hz, not the model's rate
  double feed_rate, per_step; // the rate fed, and fed frames per model step
  std::vector<bool> body;
  int n_body;
  Eigen::MatrixXd Y;                 // every segment's frames, back to back
  std::vector<Eigen::Index> start;   // each segment's first row in Y
  Eigen::Index start_of_segment = 0; // the one being fed
  std::shared_ptr<const BasisTable> table;
  Estimator est, average;
  Forecast fc, fa;
  Scorer scorer;
  PoseScorer poses;
  BodyScorer body3d;  // the 3D forecast, on segments with root poses
  RootPose root_pose;  // the fed frame's
  std::optional<StyleMatcher> matcher;  // with opt.style_at_s and trial postures
  Eigen::Index skip;  // frames not scored at a segment's start
  std::vector<std::pair<std::string, Eigen::Index>> traced;  // channels whose traces are kept
};

/// Throws Error on a segment of the wrong width or without frames at the stream rate.
void check_segments(const std::vector<Segment>& segments, int D, bool fed, double feed_rate) {
  for (const auto& s : segments) {
    if (s.frames.cols() != D)
      throw Error("eval: segment " + s.name + " has " + std::to_string(s.frames.cols()) + " channels, the model " +
                  std::to_string(D));
    if (fed && (s.feed.rows() < 1 || s.feed.cols() != D))
      throw Error("eval: segment " + s.name + " has no " + std::to_string(D) + "-channel frames at the stream rate " +
                  std::to_string(feed_rate) + " Hz");
    if (s.root_poses.size() > 0 && fed && s.feed_root_poses.rows() != s.feed.rows())
      throw Error("eval: segment " + s.name + " has root poses at the model's rate but not for each of its " +
                  std::to_string(s.feed.rows()) + " frames at the stream rate");
  }
}

OnlineRun::OnlineRun(const std::shared_ptr<const Model>& m, const std::vector<Segment>& segments,
                     const EstimatorConfig& config, const EvalOptions& o)
    : model(*m),
      opt(o),
      D(m->channel_count()),
      N(static_cast<int>(std::lround(o.horizon_s * m->rate_hz))),
      rate(m->rate_hz),
      dt(1.0 / m->rate_hz),
      fed(o.stream_rate_hz > 0.0),
      feed_rate(fed ? o.stream_rate_hz : rate),
      per_step(feed_rate / rate),
      body(body_channel_mask(m->channels)),
      n_body(static_cast<int>(std::count(body.begin(), body.end(), true))),
      table(std::make_shared<const BasisTable>(*m)),
      est(m, table, config),
      average(m, table, average_model_config(config)),
      scorer{body},
      poses(*m),
      body3d(*m, N, o),
      skip(static_cast<Eigen::Index>(std::lround(o.skip_s * m->rate_hz))) {
  check_segments(segments, D, fed, feed_rate);
  if (opt.style_at_s > 0.0 && StyleMatcher::unavailable_because(model).empty()) matcher.emplace(model);
  Eigen::Index total = 0;
  for (const auto& s : segments) total += s.frames.rows();
  Y.resize(total, D);
  for (const auto& s : segments) {
    start.push_back(start.empty() ? 0 : start.back() + segments[start.size() - 1].frames.rows());
    Y.middleRows(start.back(), s.frames.rows()) = s.frames;
  }
  for (const auto& name : opt.trace_channels)
    for (size_t c = 0; c < model.channels.size(); ++c)
      if (model.channels[c] == name) traced.emplace_back(name, static_cast<Eigen::Index>(c));
}

/// MPJPE of the forecast made at truth frame t and of zero velocity, at every step.
/// Unobserved (NaN) truth channels take the forecast's value: they cannot be scored.
void score_positions(OnlineRun& run, SegmentResult& seg, Eigen::Index t) {
  PositionTable& model = seg.mpjpe["model"];
  PositionTable& zero = seg.mpjpe["zero_velocity"];
  Eigen::VectorXd truth(run.D), forecast(run.D), held(run.D);
  for (int k = 1; k <= run.N; ++k) {
    forecast = run.fc.mean.col(k - 1).cast<double>();
    truth = run.Y.row(t + k).transpose();
    held = run.Y.row(t).transpose();
    for (Eigen::Index d = 0; d < run.D; ++d) {
      if (std::isnan(truth(d))) truth(d) = forecast(d);
      if (std::isnan(held(d))) held(d) = truth(d);
    }
    model.sum_m(k - 1) += run.poses.mean_distance_m(truth, forecast);
    zero.sum_m(k - 1) += run.poses.mean_distance_m(truth, held);
    model.count(k - 1) += 1;
    zero.count(k - 1) += 1;
  }
}

/// Score the forecasts made at fed frame j (truth frame t) of a segment fed as F.
void score_frame(OnlineRun& run, SegmentResult& seg, const Eigen::MatrixXd& F, Eigen::Index j, Eigen::Index t,
                 double time) {
  const Eigen::MatrixXd& Y = run.Y;
  const int N = run.N;
  const Eigen::Index D = run.D;
  Forecast& fc = run.fc;
  run.est.forecast(N, run.dt, fc);
  run.average.forecast(N, run.dt, run.fa);
  const double e_model = run.scorer.add(seg.model, Y, t, N, [&](int k, Eigen::Index d) { return fc.mean(d, k - 1); });
  for (int k = 1; k <= N; ++k)
    for (Eigen::Index d = 0; d < D; ++d) {
      seg.covered += std::abs(fc.mean(d, k - 1) - Y(t + k, d)) <= 2.0 * fc.std(d, k - 1) ? 1 : 0;
      seg.counted += 1;
    }
  seg.channel_sse += (fc.mean.col(N - 1).cast<double>() - Y.row(t + N).transpose()).array().square().matrix();
  const double e_zero =
      run.scorer.add(seg.baselines["zero_velocity"], Y, t, N, [&](int, Eigen::Index d) { return Y(t, d); });
  // Velocity from the last two fed frames, within the segment, per model step.
  run.scorer.add(seg.baselines["constant_velocity"], Y, t, N, [&](int k, Eigen::Index d) {
    return Y(t, d) + (j > 0 ? k * run.per_step * (F(j, d) - F(j - 1, d)) : 0.0);
  });
  const double e_avg = run.scorer.add(seg.baselines["average_model"], Y, t, N,
                                      [&](int k, Eigen::Index d) { return run.fa.mean(d, k - 1); });
  if (run.poses.active()) score_positions(run, seg, t);
  if (!seg.body.empty()) run.body3d.score(seg, t - run.start_of_segment, time, fc, run.est);
  if (!run.opt.keep_series) return;
  seg.t_s.push_back(time);
  seg.horizon_rmse.push_back(e_model);
  seg.horizon_rmse_zero.push_back(e_zero);
  seg.horizon_rmse_average.push_back(e_avg);
  const auto sd = fc.std.col(N - 1).cast<double>();
  const auto miss = (fc.mean.col(N - 1).cast<double>() - Y.row(t + N).transpose()).array().abs();
  seg.horizon_sd_rms.push_back(std::sqrt(sd.squaredNorm() / static_cast<double>(D)));
  seg.horizon_coverage.push_back(static_cast<double>((miss <= 2.0 * sd.array()).count()) / static_cast<double>(D));
  for (size_t i = 0; i < run.traced.size(); ++i) {
    seg.traces[i].t_s.push_back(time + N * run.dt);
    seg.traces[i].predicted.push_back(fc.mean(run.traced[i].second, N - 1));
    seg.traces[i].observed.push_back(Y(t + N, run.traced[i].second));
  }
}

/// The hindsight bounds of a segment at the model's rate (fed frame j is frame s0 + j),
/// from the filter's phases and speeds after each frame.
void score_bounds(OnlineRun& run, SegmentResult& seg, const Segment& segment, Eigen::Index s0,
                  const std::vector<double>& phase_at, const std::vector<double>& omega_at,
                  const std::vector<Eigen::Index>& scored_at) {
  const Eigen::MatrixXd& X = segment.frames;
  const int bins = run.opt.bound_bins, N = run.N;
  const MeanCycle cycle(X, phase_at, bins);
  // Each frame from the mean of the segment's other cycles: its own half-cycle either
  // side left out, so a trial with two or three cycles is not read back to itself.
  // The window moves along the segment, so this is linear in its length.
  const auto own = own_cycles(phase_at);
  Eigen::MatrixXd others = Eigen::MatrixXd::Constant(X.rows(), run.D, std::numeric_limits<double>::quiet_NaN());
  MeanCycle rest(X, phase_at, bins);
  for (Eigen::Index i = run.skip + 1; i < X.rows(); ++i) {
    const auto [lo, hi] = own[static_cast<size_t>(i)];
    if (hi <= lo) continue;
    rest.exclude(lo, hi);
    for (Eigen::Index d = 0; d < run.D; ++d) others(i, d) = rest.at(phase_at[static_cast<size_t>(i)], d);
  }
  for (const char* b : kBounds) seg.bounds[b].resize(N, run.D, run.n_body);
  const double dt = run.dt;
  for (const Eigen::Index t : scored_at) {
    const auto j = static_cast<size_t>(t - s0);
    run.scorer.add(seg.bounds["own_cycle_reached_phase"], run.Y, t, N,
                   [&](int k, Eigen::Index d) { return cycle.at(phase_at[j + static_cast<size_t>(k)], d); });
    run.scorer.add(seg.bounds["own_cycle_forecast_phase"], run.Y, t, N,
                   [&](int k, Eigen::Index d) { return cycle.at(phase_at[j] + omega_at[j] * k * dt, d); });
    run.scorer.add(seg.bounds["own_other_cycles_reached_phase"], run.Y, t, N,
                   [&](int k, Eigen::Index d) { return others(static_cast<Eigen::Index>(j) + k, d); });
  }
}

/// Feed one segment (continuing the stream), scoring every frame on the model's grid.
SegmentResult run_segment(OnlineRun& run, const Segment& segment, Eigen::Index s0) {
  SegmentResult seg;
  seg.name = segment.name;
  seg.frames = static_cast<int>(segment.frames.rows());
  seg.model.resize(run.N, run.D, run.n_body);
  seg.channel_sse = Eigen::VectorXd::Zero(run.D);
  for (const char* b : kBaselines) seg.baselines[b].resize(run.N, run.D, run.n_body);
  if (run.poses.active()) {
    for (const char* p : {"model", "zero_velocity"}) seg.mpjpe[p].resize(run.N);
    seg.mpjpe_joints = run.poses.joints();
  }
  if (run.opt.keep_series)
    for (const auto& [name, c] : run.traced) seg.traces.push_back(ChannelTrace{name, {}, {}, {}});
  const Eigen::Index s1 = s0 + segment.frames.rows();
  const Eigen::MatrixXd& F = run.fed ? segment.feed : segment.frames;  // what is fed, at feed_rate
  const bool rooted = segment.root_poses.size() > 0;
  if (rooted && run.body3d.active()) run.body3d.begin(segment, seg);
  run.start_of_segment = s0;
  const Eigen::MatrixXd& fed_poses = run.fed ? segment.feed_root_poses : segment.root_poses;
  std::vector<double> phase_at(static_cast<size_t>(F.rows()), std::numeric_limits<double>::quiet_NaN());
  std::vector<double> omega_at = phase_at;  // per fed frame: the filter's, after it
  std::vector<Eigen::Index> scored_at;
  for (Eigen::Index j = 0; j < F.rows(); ++j) {
    const double time = static_cast<double>(s0) * run.dt + static_cast<double>(j) / run.feed_rate;
    if (rooted) run.root_pose = root_pose_row(fed_poses, j);
    run.est.update(time, F.row(j).transpose(), rooted ? &run.root_pose : nullptr);
    if (run.est.initialised()) {
      phase_at[static_cast<size_t>(j)] = run.est.phase();
      omega_at[static_cast<size_t>(j)] = run.est.omega();
    }
    run.average.update(time, F.row(j).transpose());
    const double elapsed_s = static_cast<double>(j + 1) / run.feed_rate;
    if (run.matcher && !seg.style && (elapsed_s >= run.opt.style_at_s - 1e-9 || j + 1 == F.rows())) {
      seg.style = run.matcher->match(run.est.style(), run.est.offset());
      seg.style_at_s_used = elapsed_s;
    }
    // Scored where the frame falls on the model's grid (frame t of the truth).
    const double x = time * run.rate;
    const auto t = static_cast<Eigen::Index>(std::lround(x));
    if (std::abs(x - static_cast<double>(t)) > 1e-6 || t >= s1) continue;
    if (t - s0 < run.skip || t + run.N >= s1) continue;
    ++seg.scored;
    scored_at.push_back(t);
    score_frame(run, seg, F, j, t, time);
  }
  if (run.opt.hindsight_bounds) score_bounds(run, seg, segment, s0, phase_at, omega_at, scored_at);
  seg.coverage_2std = seg.counted > 0 ? seg.covered / seg.counted : 0.0;
  seg.convergence_s = convergence_time(seg, static_cast<double>(s0) * run.dt);
  return seg;
}

}  // namespace

EvalResult evaluate_online(const std::shared_ptr<const Model>& model, const std::vector<Segment>& segments,
                           const EstimatorConfig& config, const EvalOptions& opt) {
  if (std::lround(opt.horizon_s * model->rate_hz) < 1) throw Error("eval: the horizon must be at least one frame");
  if (opt.hindsight_bounds && (opt.stream_rate_hz > 0.0 || opt.bound_bins < 4))
    throw Error("eval: the hindsight bounds need the model's rate and at least 4 phase bins");
  OnlineRun run(model, segments, config, opt);
  EvalResult result;
  result.rate_hz = run.rate;
  result.horizon_s = run.N * run.dt;
  result.steps = run.N;
  result.protocol = "online";
  for (size_t si = 0; si < segments.size(); ++si) result.segments.push_back(run_segment(run, segments[si], run.start[si]));
  pool_overall(result);
  return result;
}

EvalResult evaluate_offline(const std::shared_ptr<const Model>& model, const std::vector<Segment>& segments,
                            const EstimatorConfig& config, double adapt_s) {
  const int D = model->channel_count();
  const double rate = model->rate_hz, dt = 1.0 / rate;
  const auto body = body_channel_mask(model->channels);
  const int n_body = static_cast<int>(std::count(body.begin(), body.end(), true));
  const BasisTable table(*model);
  EstimatorConfig fixed = config;
  fixed.em.offsets = false;
  EvalResult result;
  result.rate_hz = rate;
  result.protocol = "offline";
  Scorer scorer{body};
  const auto adapt = static_cast<Eigen::Index>(std::lround(adapt_s * rate));
  for (const auto& s : segments) {
    if (s.frames.cols() != D) throw Error("eval: segment " + s.name + " has the wrong number of channels");
    const Eigen::Index T = s.frames.rows();
    if (adapt < 3 || adapt >= T)
      throw Error("eval: " + s.name + " has " + std::to_string(T) + " frames, too few for " + std::to_string(adapt_s) +
                  " s of adaptation and a prediction");
    const int N = static_cast<int>(T - adapt);
    SegmentResult seg;
    seg.name = s.name;
    seg.frames = static_cast<int>(T);
    seg.scored = 1;
    seg.model.resize(N, D, n_body);
    for (const char* b : {"zero_velocity", "constant_velocity", "average_model"}) seg.baselines[b].resize(N, D, n_body);
    const Eigen::MatrixXd head = s.frames.topRows(adapt);
    const OfflineFit fit = fit_offline(model, table, head, rate, config);
    const OfflineFit avg = fit_offline(model, table, head, rate, fixed, 1);  // E-step only: style stays the mean
    Forecast fc, fa;
    forecast_offline(fit, *model, table, config, N, dt, fc);
    forecast_offline(avg, *model, table, fixed, N, dt, fa);
    const Eigen::Index t = adapt - 1;  // the last adapted frame; step k is frame t + k
    scorer.add(seg.model, s.frames, t, N, [&](int k, Eigen::Index d) { return fc.mean(d, k - 1); });
    scorer.add(seg.baselines["zero_velocity"], s.frames, t, N, [&](int, Eigen::Index d) { return s.frames(t, d); });
    scorer.add(seg.baselines["constant_velocity"], s.frames, t, N,
               [&](int k, Eigen::Index d) { return s.frames(t, d) + k * (s.frames(t, d) - s.frames(t - 1, d)); });
    scorer.add(seg.baselines["average_model"], s.frames, t, N,
               [&](int k, Eigen::Index d) { return fa.mean(d, k - 1); });
    for (int k = 1; k <= N; ++k)
      for (Eigen::Index d = 0; d < D; ++d) {
        seg.covered += std::abs(fc.mean(d, k - 1) - s.frames(t + k, d)) <= 2.0 * fc.std(d, k - 1) ? 1 : 0;
        seg.counted += 1;
      }
    seg.coverage_2std = seg.covered / seg.counted;
    seg.convergence_s = std::numeric_limits<double>::quiet_NaN();
    result.steps = std::max(result.steps, N);
    result.segments.push_back(std::move(seg));
  }
  result.horizon_s = result.steps * dt;
  pool_overall(result);
  return result;
}

}  // namespace phasecast
