#include "phasecast/training.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <filesystem>
#include <utility>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "phasecast/signal.h"
#include "phasecast/version.h"

namespace phasecast {

namespace {


struct PreparedTrial {
  size_t clip = 0;           // index into the clips
  Eigen::MatrixXd frames;    // T x D at the training rate, deglitched
  double period_frames = 0;  // at the training rate
  Eigen::MatrixXd fine;      // mean cycle on the fine grid, starting at frame 0
  double shift = 0;          // fraction of a cycle: model phase 0 is at trial cycle fraction `shift`
  Eigen::MatrixXd cycle;     // C x D aligned mean cycle
};

/// Best phase (rad) of frame y against a style's mean on a fine phase table,
/// searched within +-window rad of `guess`, refined by a parabola through the best point.
double fit_phase(const Eigen::MatrixXd& table, const Eigen::RowVectorXd& y, double guess, double window) {
  const auto G = table.rows();
  const double step = kTwoPi / static_cast<double>(G);
  const auto half = static_cast<Eigen::Index>(std::ceil(window / step));
  const auto centre = static_cast<Eigen::Index>(std::llround(guess / step));
  auto cost = [&](Eigen::Index k) { return (table.row(((k % G) + G) % G) - y).squaredNorm(); };
  Eigen::Index best = centre;
  double best_cost = cost(centre);
  for (Eigen::Index k = centre - half; k <= centre + half; ++k)
    if (const double c = cost(k); c < best_cost) {
      best_cost = c;
      best = k;
    }
  const double cm = cost(best - 1), cp = cost(best + 1);
  const double denom = cm - 2.0 * best_cost + cp;
  const double off = denom > 0 ? std::clamp(0.5 * (cm - cp) / denom, -0.5, 0.5) : 0.0;
  return (static_cast<double>(best) + off) * step;
}

/// The orthonormal row-space basis of the rank-J SVD of the cycles of every trial but s:
/// from the top J eigenvectors u_j of their Gram matrix, b_j = Y_o^T u_j / sqrt(lambda_j).
/// (A trial's own cycle in the span would pin it to its current shift.)
std::vector<Eigen::MatrixXd> others_basis(const std::vector<Eigen::MatrixXd>& cycles, size_t s, const TrainOptions& opt) {
  std::vector<size_t> others;
  for (size_t o = 0; o < cycles.size(); ++o)
    if (o != s) others.push_back(o);
  const auto n = static_cast<Eigen::Index>(others.size());
  Eigen::MatrixXd gram(n, n);
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = 0; b <= a; ++b)
      gram(a, b) = gram(b, a) =
          (cycles[others[static_cast<size_t>(a)]].array() * cycles[others[static_cast<size_t>(b)]].array()).sum();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);  // ascending eigenvalues
  std::vector<Eigen::MatrixXd> bases;
  for (int j = 0; j < opt.styles; ++j) {
    const Eigen::Index col = n - 1 - j;
    const double lambda = eig.eigenvalues()(col);
    if (!(lambda > 0)) break;
    Eigen::MatrixXd b = Eigen::MatrixXd::Zero(cycles[s].rows(), cycles[s].cols());
    for (Eigen::Index a = 0; a < n; ++a) b += eig.eigenvectors()(a, col) * cycles[others[static_cast<size_t>(a)]];
    bases.push_back(b / std::sqrt(lambda));
  }
  return bases;
}

/// The trial's shift (a fraction of its cycle, [0, 1)) whose cycle the bases explain
/// best: over the whole circle in the first round, then near the current shift; refined
/// to a parabola's vertex between the alignment grid's phases.
double best_shift(const PreparedTrial& p, const std::vector<Eigen::MatrixXd>& bases, int round,
                  const TrainOptions& opt) {
  const int N = opt.alignment_phases;
  const int centre = static_cast<int>(std::lround(p.shift * N)) % N;
  const int half = round == 1 ? N / 2 : std::max(2, N / 32);
  auto unexplained = [&](int k) {
    const Eigen::MatrixXd y = resample_cycle(p.fine, opt.phases, static_cast<double>(k) / N);
    double explained = 0.0;
    for (const auto& b : bases) {
      const double projection = (b.array() * y.array()).sum();
      explained += projection * projection;
    }
    return y.squaredNorm() - explained;
  };
  int best = centre;
  double u0 = unexplained(centre);
  for (int k = centre - half; k < centre + half; ++k)
    if (const double u = unexplained(((k % N) + N) % N); u < u0) {
      u0 = u;
      best = ((k % N) + N) % N;
    }
  const double um = unexplained((best + N - 1) % N), up = unexplained((best + 1) % N);
  const double denom = um - 2.0 * u0 + up;
  const double off = denom > 0 ? std::clamp(0.5 * (um - up) / denom, -0.5, 0.5) : 0.0;
  double shift = (best + off) / N;
  shift -= std::floor(shift);
  return shift;
}

/// Beyond the paper: cross-correlation (eq. 4) between trials whose waveforms differ
/// is biased, and a misaligned trial costs the factorisation extra rank. Alternate a
/// rank-J SVD of the other trials' aligned cycles with re-choosing each trial's shift
/// as the one whose C x D cycle that J-dimensional span explains best (the reference
/// stays at 0). Needs S > J + 1.
/// Returns the rounds run; updates shifts, cycles.
int refine_alignment(std::vector<PreparedTrial>& trials, size_t ref, std::vector<Eigen::MatrixXd>& cycles,
                     const TrainOptions& opt) {
  int round = 0;
  while (round < opt.alignment_iterations) {
    ++round;
    double largest_change = 0.0;
    for (size_t s = 0; s < trials.size(); ++s) {
      if (s == ref) continue;
      PreparedTrial& p = trials[s];
      const double shift = best_shift(p, others_basis(cycles, s, opt), round, opt);
      largest_change = std::max(largest_change, std::abs(std::remainder(shift - p.shift, 1.0)));
      p.shift = shift;
      p.cycle = resample_cycle(p.fine, opt.phases, shift);
      cycles[s] = p.cycle;
    }
    if (largest_change < 1e-4) break;
  }
  return round;
}

double variance_of(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return s / static_cast<double>(v.size() - 1);
}

}  // namespace

namespace {

/// What the pipeline's steps share: the input, the options, the report they fill and
/// where progress lines go.
struct Pipeline {
  const std::vector<MotionClip>& clips;
  const TrainOptions& opt;
  const Progress& progress;
  TrainReport report;

  void say(const std::string& line) const {
    if (progress) progress(line);
  }
  TrialReport& report_of(const PreparedTrial& p) {
    for (auto& tr : report.trials)
      if (tr.name == clips[p.clip].name) return tr;
    throw Error("internal: trial report missing");
  }
};

void check_options(const std::vector<MotionClip>& clips, const TrainOptions& opt) {
  if (clips.empty()) throw Error("train: no trials given");
  if (opt.phases < 8) throw Error("train: --phases must be at least 8, got " + std::to_string(opt.phases));
  if (opt.styles < 1) throw Error("train: --styles must be at least 1, got " + std::to_string(opt.styles));
  if (!(opt.rate_hz > 0)) throw Error("train: --rate must be positive");
}

/// Step 1 for one clip: condition, resample, estimate the period (eq. 3) and the fine
/// mean cycle. Returns false (with the reason in its report) for a clip that is not periodic.
bool prepare_trial(Pipeline& pl, size_t i, const std::vector<std::string>& layout, PreparedTrial& p, TrialReport& tr) {
  const MotionClip& clip = pl.clips[i];
  const TrainOptions& opt = pl.opt;
  tr.name = clip.name;
  Eigen::MatrixXd native = joints_in_layout(clip, layout);
  const DeglitchReport dg = unwrap_and_deglitch(native, opt.max_jump_deg);
  for (size_t d = 0; d < dg.wraps.size(); ++d) {
    tr.wraps_removed += dg.wraps[d];
    tr.jumps_removed += dg.jumps[d];
  }
  p.clip = i;
  p.frames = resample(native, clip.rate_hz, opt.rate_hz);
  tr.frames = static_cast<int>(p.frames.rows());
  const PeriodEstimate pe = estimate_period(p.frames, opt.rate_hz, opt.period);
  tr.period_s = pe.period_frames / opt.rate_hz;
  tr.period_score = pe.score;
  if (!pe.periodic) {
    tr.excluded_because = pe.reason;
  } else if (p.frames.rows() - 1 < pe.period_frames) {
    tr.excluded_because = "shorter than one cycle";
  } else {
    p.period_frames = pe.period_frames;
    tr.cycles = static_cast<int>(std::floor((p.frames.rows() - 1) / pe.period_frames + 1e-9));
    p.fine = mean_cycle(p.frames, p.period_frames, opt.alignment_phases);
    tr.used = true;
  }
  std::ostringstream msg;
  msg.precision(3);
  msg << "trial " << tr.name << ": " << tr.frames << " frames, ";
  if (tr.used) msg << "period " << tr.period_s << " s (score " << tr.period_score << ", " << tr.cycles << " cycles)";
  else msg << "EXCLUDED: " << tr.excluded_because << " (best period " << tr.period_s << " s, score " << tr.period_score << ")";
  pl.say(msg.str());
  return tr.used;
}

/// Step 1: every clip prepared; the periodic ones kept.
std::vector<PreparedTrial> prepare_trials(Pipeline& pl, const std::vector<std::string>& layout) {
  std::vector<PreparedTrial> trials;
  for (size_t i = 0; i < pl.clips.size(); ++i) {
    PreparedTrial p;
    TrialReport tr;
    if (prepare_trial(pl, i, layout, p, tr)) trials.push_back(std::move(p));
    pl.report.trials.push_back(tr);
  }
  const int S = static_cast<int>(trials.size());
  if (S < pl.opt.styles)
    throw Error("train: " + std::to_string(S) + " periodic trials remain but " + std::to_string(pl.opt.styles) +
                " style components were requested (use --styles " + std::to_string(std::max(S, 1)) + " or add trials)");
  return trials;
}

/// Step 2, phase alignment (eq. 4-5): to the shortest-period trial by circular
/// cross-correlation, then refined for the rank-J model. Returns the C x D aligned cycles.
std::vector<Eigen::MatrixXd> align_trials(Pipeline& pl, std::vector<PreparedTrial>& trials) {
  const TrainOptions& opt = pl.opt;
  size_t ref = 0;
  for (size_t s = 1; s < trials.size(); ++s)
    if (trials[s].period_frames < trials[ref].period_frames) ref = s;
  pl.report.reference_trial = pl.clips[trials[ref].clip].name;
  std::vector<Eigen::MatrixXd> cycles;
  for (auto& p : trials) {
    p.shift = circular_alignment(p.fine, trials[ref].fine);
    p.cycle = resample_cycle(p.fine, opt.phases, p.shift);
    pl.report_of(p).phase_shift_rad = kTwoPi * p.shift;
    cycles.push_back(p.cycle);
  }
  const int S = static_cast<int>(trials.size());
  pl.say("aligned " + std::to_string(S) + " trials to " + pl.report.reference_trial + " (shortest period)");
  if (opt.alignment_iterations > 0 && S > opt.styles + 1) {
    const int rounds = refine_alignment(trials, ref, cycles, opt);
    for (auto& p : trials) pl.report_of(p).phase_shift_rad = kTwoPi * p.shift;
    pl.say("alignment refined for the rank-" + std::to_string(opt.styles) + " model in " + std::to_string(rounds) +
           " rounds");
  }
  return cycles;
}

/// Step 3: bilinear factorisation (eq. 6) and MAP refinement (eq. 7-10).
BilinearFactors factorise(Pipeline& pl, const std::vector<Eigen::MatrixXd>& cycles) {
  BilinearFactors factors = factorise_svd(cycles, pl.opt.styles);
  pl.report.singular_values = factors.singular_values;
  std::ostringstream sv;
  sv.precision(4);
  sv << "singular values:";
  for (Eigen::Index k = 0; k < factors.singular_values.size(); ++k) sv << ' ' << factors.singular_values(k);
  pl.say(sv.str());
  if (!pl.opt.map_refinement) {
    factors.normalise();
    return factors;
  }
  pl.say("MAP refinement (L-BFGS, GPDM smoothness prior)...");
  pl.report.map = refine_map(factors, cycles, pl.opt.map_iterations);
  pl.report.map_ran = true;
  std::ostringstream msg;
  msg << "MAP: negative log posterior " << pl.report.map.objective_before << " -> " << pl.report.map.objective_after
      << " in " << pl.report.map.iterations << " iterations";
  pl.say(msg.str());
  return factors;
}

/// Step 4: one GP per basis over the phase circle (eq. 11), hyperparameters by ML-II.
Model fit_bases(Pipeline& pl, const BilinearFactors& factors, const std::vector<std::string>& layout) {
  Model model;
  model.channels = layout;
  model.rate_hz = pl.opt.rate_hz;
  model.phases = pl.opt.phases;
  model.producer = std::string("phasecast ") + version();
  for (int j = 0; j < pl.opt.styles; ++j) {
    const Eigen::MatrixXd& B = factors.bases[static_cast<size_t>(j)];
    const GpHyper h = fit_gp_hyper(B);
    model.bases.emplace_back(h, B);
    pl.report.gp_hyper.push_back(h);
    pl.report.gp_log_likelihood.push_back(gp_log_marginal_likelihood(B, h));
    std::ostringstream msg;
    msg.precision(4);
    msg << "GP basis " << j << ": b1 " << h.signal_variance << ", b2 " << h.inv_length_sq << ", b3 " << h.linear_variance
        << ", 1/b4 " << 1.0 / h.noise_precision << ", log ML " << pl.report.gp_log_likelihood.back();
    pl.say(msg.str());
  }
  model.mean_style = factors.styles.colwise().mean().transpose();
  model.singular_values = factors.singular_values;
  return model;
}

/// What the trials' frames say about the noise: squared residuals per channel, one-step
/// phase-deviation increments (rad), and changes of the half-cycle mean omega (rad/s)
/// with their time spans (s).
struct NoiseSamples {
  Eigen::VectorXd r_sum;
  Eigen::Index r_count = 0;
  std::vector<double> phase_steps, omega_steps, omega_step_dt;
};

/// One trial's frames against its style's mean: each frame's phase by a local search
/// around the alignment's phase (into phase_rad); the residuals into R, the phase's
/// increments and its half-cycle speed changes into Q.
void sample_noise(const Model& model, const PreparedTrial& p, const Eigen::VectorXd& w, double omega,
                  const TrainOptions& opt, NoiseSamples& n, std::vector<double>& phase_rad) {
  const double dt = 1.0 / opt.rate_hz;
  const int G = opt.alignment_phases;
  const Eigen::Index D = p.frames.cols();
  Eigen::MatrixXd table(G, D);
  for (int g = 0; g < G; ++g) table.row(g) = model.mean(kTwoPi * g / G, w).transpose();
  const Eigen::Index T = p.frames.rows();
  std::vector<double> deviation(static_cast<size_t>(T));  // fitted phase - constant-rate phase, rad
  double prev_fit = 0.0;
  for (Eigen::Index t = 0; t < T; ++t) {
    double nominal = kTwoPi * (static_cast<double>(t) / p.period_frames - p.shift);
    nominal -= kTwoPi * std::floor(nominal / kTwoPi);
    const double fit = fit_phase(table, p.frames.row(t), nominal, std::numbers::pi / 3.0);
    phase_rad.push_back(fit);
    const Eigen::RowVectorXd resid = p.frames.row(t) - model.mean(fit, w).transpose();
    n.r_sum += resid.transpose().cwiseAbs2();
    ++n.r_count;
    double dev = std::remainder(fit - nominal, kTwoPi);
    if (t > 0) dev = prev_fit + std::remainder(dev - prev_fit, kTwoPi);  // unwrap
    deviation[static_cast<size_t>(t)] = prev_fit = dev;
    if (t > 0) n.phase_steps.push_back(dev - deviation[static_cast<size_t>(t - 1)]);
  }
  const auto window = static_cast<Eigen::Index>(std::floor(p.period_frames / 2.0));
  if (window < 2) return;
  std::vector<double> omega_windows;
  for (Eigen::Index a = 0; a + window < T; a += window)
    omega_windows.push_back(omega + (deviation[static_cast<size_t>(a + window)] - deviation[static_cast<size_t>(a)]) /
                                        (static_cast<double>(window) * dt));
  for (size_t k = 1; k < omega_windows.size(); ++k) {
    n.omega_steps.push_back(omega_windows[k] - omega_windows[k - 1]);
    n.omega_step_dt.push_back(static_cast<double>(window) * dt);
  }
}

/// Step 5: the training styles with their reconstruction error, the speed range, and the
/// noise R and Q. Returns each trial's frames' phases.
std::vector<std::vector<double>> fit_styles_and_noise(Pipeline& pl, const std::vector<PreparedTrial>& trials,
                                                      const BilinearFactors& factors, Model& model) {
  const TrainOptions& opt = pl.opt;
  const double dt = 1.0 / opt.rate_hz;
  NoiseSamples n;
  std::vector<std::vector<double>> phases;
  n.r_sum = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.channels.size()));
  model.omega_min = std::numeric_limits<double>::infinity();
  model.omega_max = 0.0;
  for (size_t s = 0; s < trials.size(); ++s) {
    const PreparedTrial& p = trials[s];
    TrialReport& tr = pl.report_of(p);
    const Eigen::VectorXd w = factors.styles.row(static_cast<Eigen::Index>(s)).transpose();
    Eigen::MatrixXd recon(opt.phases, p.cycle.cols());
    for (int c = 0; c < opt.phases; ++c) recon.row(c) = model.mean(kTwoPi * c / opt.phases, w).transpose();
    tr.rmse_deg = std::sqrt((recon - p.cycle).array().square().mean());
    model.training.push_back(TrainingStyle{tr.name, tr.period_s, tr.phase_shift_rad, tr.rmse_deg, w,
                                           p.cycle.colwise().mean().transpose()});
    const double omega = kTwoPi / (p.period_frames * dt);
    model.omega_min = std::min(model.omega_min, omega);
    model.omega_max = std::max(model.omega_max, omega);
    sample_noise(model, p, w, omega, opt, n, phases.emplace_back());
  }
  model.r_deg2 = n.r_sum / static_cast<double>(std::max<Eigen::Index>(n.r_count, 1));
  // Q as spectral densities: the phase noise from one-step increments of the phase
  // deviation (an upper bound: it includes the per-frame fitting noise); the omega
  // random walk from changes of the half-cycle mean omega between neighbouring windows.
  model.q_phase = variance_of(n.phase_steps) / dt;
  if (!n.omega_steps.empty()) {
    double mean_span = 0;
    for (double v : n.omega_step_dt) mean_span += v;
    mean_span /= static_cast<double>(n.omega_step_dt.size());
    model.q_omega = variance_of(n.omega_steps) / mean_span;
  }
  std::ostringstream msg;
  msg.precision(4);
  msg << "noise: q_omega " << model.q_omega << " rad^2/s^3, q_phase " << model.q_phase << " rad^2/s, R "
      << std::sqrt(model.r_deg2.mean()) << " deg rms; omega range " << model.omega_min << ".." << model.omega_max
      << " rad/s";
  pl.say(msg.str());
  return phases;
}

/// A clip's frames of its whole skeleton (skeleton_frames) with their columns in the
/// order of `target`'s channels, matched by name.
Eigen::MatrixXd frames_on(const MotionClip& clip, const Skeleton& target) {
  const Eigen::MatrixXd own = skeleton_frames(clip);
  Eigen::MatrixXd out(own.rows(), target.channel_count());
  for (int c = 0; c < target.channel_count(); ++c) {
    const std::string& name = target.channels[static_cast<size_t>(c)].name;
    const int from = clip.skeleton->find_channel(name);
    if (from < 0) throw Error("trial " + clip.name + " has no channel '" + name + "'");
    out.col(c) = own.col(from);
  }
  return out;
}

/// Step 6: the root motion (root_model.h) from the root chain of every used trial, at the
/// phases step 5 gave its frames and its cadence. None, and the reason said, for trials
/// without a skeleton or whose root does not travel one way.
void fit_root_motion(Pipeline& pl, const std::vector<PreparedTrial>& trials,
                     const std::vector<std::vector<double>>& phases, Model& model) {
  const auto& skeleton = pl.clips[0].skeleton;
  if (!skeleton) {
    pl.say("root motion: none, the trials have no skeleton");
    return;
  }
  std::vector<TimedFrames> takes;
  for (const PreparedTrial& p : trials)
    takes.push_back({frames_on(pl.clips[p.clip], *skeleton), pl.clips[p.clip].rate_hz});
  RootFrame frame;
  try {
    frame = learn_root_frame(*skeleton, takes);
  } catch (const Error& e) {  // a treadmill, or a take that turns round: the joints are still learned
    pl.say(std::string("root motion: none, ") + e.what());
    return;
  }
  std::vector<RootTrial> roots;
  for (size_t s = 0; s < trials.size(); ++s) {
    const Eigen::MatrixXd native = root_motion(*skeleton, frame, takes[s].frames, takes[s].rate_hz);
    Eigen::MatrixXd at_rate = resample(native.rightCols(kRootMotionChannels), takes[s].rate_hz, pl.opt.rate_hz);
    const auto T = std::min<Eigen::Index>(at_rate.rows(), static_cast<Eigen::Index>(phases[s].size()));
    roots.push_back({at_rate.topRows(T), {phases[s].begin(), phases[s].begin() + T}, kTwoPi / model.training[s].period_s});
  }
  try {
    model.root_motion = fit_root_model(frame, roots, pl.opt.phases);
  } catch (const Error& e) {  // too few trials or cadences: the joints are still learned
    pl.say(std::string("root motion: none, ") + e.what());
    return;
  }
  std::ostringstream msg;
  msg.precision(3);
  msg << "root motion: body root " << skeleton->joints[static_cast<size_t>(frame.joint)].name << ", forward axis ("
      << frame.forward_local.transpose() << ") in its frame; noise rms";
  for (int c = 0; c < kRootMotionChannels; ++c)
    msg << " " << root_motion_channels()[static_cast<size_t>(c)] << " " << std::sqrt(model.root_motion->noise_var(c));
  pl.say(msg.str());
}

/// The first clip's skeleton, the layout's own (every channel is one of its channels),
/// named by its file's name alone: the model's bytes do not depend on where the data sat.
std::shared_ptr<const Skeleton> recorded_skeleton(const MotionClip& clip) {
  if (!clip.skeleton) return nullptr;
  auto skeleton = std::make_shared<Skeleton>(*clip.skeleton);
  skeleton->name = std::filesystem::path(skeleton->name).filename().string();
  return skeleton;
}

}  // namespace

std::vector<MotionClip> with_reference_angles(const std::vector<MotionClip>& clips) {
  if (clips.empty()) return {};
  const auto& first = clips.front().skeleton;
  std::vector<Eigen::MatrixXd> parts;
  Eigen::Index rows = 0;
  for (const MotionClip& clip : clips) {
    if (!clip.skeleton || clip.skeleton->channel_count() != first->channel_count())
      throw Error("trial " + clip.name + ": its skeleton is not that of " + clips.front().name);
    Eigen::MatrixXd in_first = frames_on(clip, *first);
    rows += in_first.rows();
    parts.push_back(std::move(in_first));
  }
  Eigen::MatrixXd all(rows, first->channel_count());
  for (Eigen::Index r = 0; const auto& p : parts) all.middleRows(std::exchange(r, r + p.rows()), p.rows()) = p;
  const auto referenced = std::make_shared<const Skeleton>(with_mean_references(*first, all));
  std::vector<MotionClip> out = clips;
  for (MotionClip& clip : out) {
    ReferenceAngles(*referenced, clip.joint_channels).from_file_rows(clip.joints);
    ReferenceAngles(*referenced, clip.root_channels).from_file_rows(clip.root);  // its skeleton's now
    clip.skeleton = referenced;
  }
  return out;
}

Model train_model(const std::vector<MotionClip>& file_clips, const TrainOptions& opt, TrainReport* report_out,
                  const Progress& progress) {
  check_options(file_clips, opt);
  std::vector<MotionClip> referenced;
  if (opt.reference_angles) referenced = with_reference_angles(file_clips);
  const std::vector<MotionClip>& clips = opt.reference_angles ? referenced : file_clips;
  Pipeline pl{clips, opt, progress, {}};
  const std::vector<std::string> layout = clips[0].joint_channels;
  std::vector<PreparedTrial> trials = prepare_trials(pl, layout);         // 1. condition, period (eq. 3)
  const std::vector<Eigen::MatrixXd> cycles = align_trials(pl, trials);  // 2. align (eq. 4-5)
  const BilinearFactors factors = factorise(pl, cycles);                 // 3. factorise (eq. 6-10)
  Model model = fit_bases(pl, factors, layout);                          // 4. GP bases (eq. 11)
  const auto phases = fit_styles_and_noise(pl, trials, factors, model);  // 5. styles, R, Q
  fit_root_motion(pl, trials, phases, model);                            // 6. root motion
  model.skeleton = recorded_skeleton(clips[0]);
  model.validate();
  if (report_out) *report_out = std::move(pl.report);
  return model;
}

}  // namespace phasecast
