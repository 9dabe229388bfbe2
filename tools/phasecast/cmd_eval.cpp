// phasecast eval: forecast accuracy against the baselines, as text, JSON and CSV.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "inputs.h"
#include "plot.h"
#include "phasecast/body_forecast.h"
#include "phasecast/error.h"
#include "phasecast/root_motion.h"
#include "phasecast/reference_angles.h"
#include "phasecast/evaluation.h"
#include "phasecast/signal.h"

namespace phasecast::cli {

namespace {

struct EvalArgs {
  std::filesystem::path model;
  std::string protocol = "online";
  std::string preset = "default";
  double horizon_s = 0.5;
  std::optional<double> lambda;
  double adapt_s = 1.67;
  std::optional<double> stream_rate_hz;
  bool bounds = false;
  double style_at_s = 2.0;
  std::vector<double> ghost_at_s = {2.0};
  std::optional<std::filesystem::path> json, csv, plot;
  MotionInputs inputs;
  std::vector<std::filesystem::path> files;
};

const char* kStepKeys[] = {"0.1", "0.2", "0.4", "0.5"};

nlohmann::ordered_json rmse_json(const ErrorTable& t, const std::vector<int>& steps, bool body) {
  nlohmann::ordered_json j;
  for (size_t i = 0; i < steps.size() && i < 4; ++i)
    j[kStepKeys[i]] = steps[i] <= t.steps() ? (body ? t.rmse_body(steps[i]) : t.rmse_all(steps[i])) : NAN;
  j["mean"] = body ? t.mean_rmse_body() : t.mean_rmse_all();
  return j;
}

nlohmann::ordered_json mpjpe_json(const PositionTable& t, const std::vector<int>& steps) {
  nlohmann::ordered_json j;
  for (size_t i = 0; i < steps.size() && i < 4; ++i) j[kStepKeys[i]] = steps[i] <= t.steps() ? t.mpjpe_mm(steps[i]) : NAN;
  return j;
}

/// The nearest training style and the distance to every training trial, nearest first.
nlohmann::ordered_json style_json(const SegmentResult& s, const Model& model) {
  const StyleMatch& m = *s.style;
  nlohmann::ordered_json j;
  j["at_s"] = s.style_at_s_used;
  j["nearest"] = model.training[static_cast<size_t>(m.nearest)].trial;
  j["distances"] = nlohmann::ordered_json::object();
  for (const size_t i : nearest_first(m)) j["distances"][model.training[i].trial] = m.distance[i];
  return j;
}

/// A 3D table's figures at the report steps and over every step.
nlohmann::ordered_json body_json(const BodyTable& t, const std::vector<int>& steps) {
  nlohmann::ordered_json j;
  auto by_step = [&](double (BodyTable::*f)(int) const) {
    nlohmann::ordered_json v;
    for (size_t i = 0; i < steps.size() && i < 4; ++i) v[kStepKeys[i]] = steps[i] <= t.steps() ? (t.*f)(steps[i]) : NAN;
    v["mean"] = (t.*f)(0);
    return v;
  };
  j["global_mpjpe_mm"] = by_step(&BodyTable::global_mm);
  j["relative_mpjpe_mm"] = by_step(&BodyTable::relative_mm);
  j["root_error_mm"] = by_step(&BodyTable::root_mm);
  j["heading_error_deg"] = by_step(&BodyTable::heading_deg);
  if (t.counted > 0) j["coverage_2std"] = t.coverage();
  return j;
}


nlohmann::ordered_json segment_json(const SegmentResult& s, const std::vector<int>& steps, const Model& model) {
  const std::vector<std::string>& channels = model.channels;
  nlohmann::ordered_json j;
  j["file"] = s.name;
  j["frames"] = s.frames;
  j["scored_frames"] = s.scored;
  j["rmse_deg"] = rmse_json(s.model, steps, false);
  j["rmse_deg_body"] = rmse_json(s.model, steps, true);
  j["convergence_s"] = std::isfinite(s.convergence_s) ? nlohmann::ordered_json(s.convergence_s) : nlohmann::ordered_json();
  j["coverage_2std"] = s.coverage_2std;
  for (const auto& [name, table] : s.baselines)
    j["baselines"][name] = {{"rmse_deg", rmse_json(table, steps, false)}, {"rmse_deg_body", rmse_json(table, steps, true)}};
  if (s.channel_sse.size() == static_cast<Eigen::Index>(channels.size()) && s.scored > 0)
    for (size_t d = 0; d < channels.size(); ++d)  // at the horizon, the order of the model's channels
      j["rmse_deg_by_channel"][channels[d]] = std::sqrt(s.channel_sse(static_cast<Eigen::Index>(d)) / s.scored);
  if (!s.mpjpe.empty()) j["mpjpe_joints"] = s.mpjpe_joints;
  for (const auto& [name, table] : s.mpjpe) j["mpjpe_mm"][name] = mpjpe_json(table, steps);
  if (s.style) j["style"] = style_json(s, model);
  if (!s.body.empty()) {
    j["body"]["joints"] = s.body_joints;
    j["body"]["scored_joints"] = s.body_scored;
    for (const char* name : kBodyPredictors) j["body"][name] = body_json(s.body.at(name), steps);
  }
  for (const auto& [name, table] : s.bounds)
    j["hindsight_bounds"][name] = {{"rmse_deg", rmse_json(table, steps, false)},
                                   {"rmse_deg_body", rmse_json(table, steps, true)}};
  return j;
}

/// MPJPE (mm) of the model and of zero velocity, by forward kinematics of the model's skeleton.
void print_mpjpe(const EvalResult& r, const std::vector<int>& steps) {
  if (r.overall.mpjpe.empty()) return;
  fmt::print("MPJPE in mm over the {} points the model's channels move (root-relative), model [zero velocity]\n",
             r.overall.mpjpe_joints);
  fmt::print("  {:<10} {:>15} {:>15} {:>15} {:>15}\n", "segment", "0.1 s", "0.2 s", "0.4 s", "0.5 s");
  auto row = [&](const SegmentResult& s) {
    const PositionTable &m = s.mpjpe.at("model"), &z = s.mpjpe.at("zero_velocity");
    auto cell = [&](int k) { return fmt::format("{:6.1f} [{:6.1f}]", m.mpjpe_mm(k), z.mpjpe_mm(k)); };
    const int n = m.steps();
    fmt::print("  {:<10} {:>15} {:>15} {:>15} {:>15}\n", s.name, cell(std::min(steps[0], n)), cell(std::min(steps[1], n)),
               cell(std::min(steps[2], n)), cell(std::min(steps[3], n)));
  };
  for (const auto& s : r.segments) row(s);
  row(r.overall);
}


/// The 3D forecast against the baselines: per segment at the horizon, then over all by step.
void print_body(const EvalResult& r, const std::vector<int>& steps) {
  const SegmentResult& all = r.overall;
  if (all.body.empty()) return;
  const int n = all.body.at("model").steps();
  fmt::print("3D, mm and degrees at {:.2f} s: global MPJPE over the {} points of the {} joints from {} down (a joint "
             "where its parent or a sibling is counted once), root-relative over the {} below it;\n"
             "  model [zero velocity | constant velocity 0.1 s | root at its 1 s mean velocity, pose rigid | the same, "
             "height held]\n",
             r.horizon_s, all.body_scored.size(), all.body_joints.size(), all.body_joints.front(),
             all.body_scored.size() - 1);
  fmt::print("  {:<10} {:>34} {:>34} {:>34} {:>30} {:>6}\n", "segment", "global MPJPE", "root-relative", "root",
             "heading", "cover");
  auto cells = [&](const SegmentResult& s, double (BodyTable::*f)(int) const, int k, const char* format) {
    std::string out = fmt::format(fmt::runtime(format), (s.body.at("model").*f)(k)) + " [";
    constexpr size_t n = std::size(kBodyPredictors);
    for (size_t i = 1; i < n; ++i)
      out += fmt::format(fmt::runtime(format), (s.body.at(kBodyPredictors[i]).*f)(k)) + (i + 1 < n ? "|" : "]");
    return out;
  };
  auto row = [&](const SegmentResult& s, int k, const std::string& label) {
    fmt::print("  {:<10} {:>34} {:>34} {:>34} {:>30} {:>5.1f}%\n", label, cells(s, &BodyTable::global_mm, k, "{:.0f}"),
               cells(s, &BodyTable::relative_mm, k, "{:.0f}"), cells(s, &BodyTable::root_mm, k, "{:.0f}"),
               cells(s, &BodyTable::heading_deg, k, "{:.1f}"), 100.0 * s.body.at("model").coverage());
  };
  for (const auto& s : r.segments)
    if (!s.body.empty()) row(s, n, s.name);
  for (size_t i = 0; i < steps.size() && i < 4; ++i)
    if (steps[i] <= n) row(all, steps[i], fmt::format("all {} s", kStepKeys[i]));
}

/// Each segment's nearest training style, and the two after it.
void print_styles(const EvalResult& r, const Model& model) {
  bool header = false;
  for (const auto& s : r.segments) {
    if (!s.style) continue;
    if (!header) fmt::print("Nearest training style (posture distance, RMS z-score; the next two after it)\n");
    header = true;
    std::string line = fmt::format("  {:<10} after {:.1f} s:", s.name, s.style_at_s_used);
    const std::vector<size_t> order = nearest_first(*s.style);
    for (size_t k = 0; k < order.size() && k < 3; ++k)
      line += fmt::format(" {} {:.2f}", model.training[order[k]].trial, s.style->distance[order[k]]);
    fmt::print("{}\n", line);
  }
}

void print_table(const EvalResult& r, const std::vector<int>& steps, const std::string& preset) {
  fmt::print("phasecast eval: {} protocol, preset {}, horizon {:.2f} s at {} Hz ({} steps)\n", r.protocol, preset,
             r.horizon_s, r.rate_hz, r.steps);
  fmt::print("RMSE in degrees over all channels [body channels]; baselines at 0.5 s\n");
  fmt::print("  {:<10} {:>6} {:>15} {:>15} {:>15} {:>15} {:>15} {:>7} {:>7} {:>8} {:>8} {:>8}\n", "segment", "scored",
             "0.1 s", "0.2 s", "0.4 s", "0.5 s", "mean", "conv_s", "cover", "zero_v", "const_v", "average");
  auto row = [&](const SegmentResult& s) {
    auto cell = [&](int k) { return fmt::format("{:6.2f} [{:6.2f}]", s.model.rmse_all(k), s.model.rmse_body(k)); };
    const int n = s.model.steps();
    fmt::print("  {:<10} {:>6} {:>15} {:>15} {:>15} {:>15} {:>15} {:>7} {:>6.1f}% {:>8.2f} {:>8.2f} {:>8.2f}\n", s.name,
               s.scored, cell(std::min(steps[0], n)), cell(std::min(steps[1], n)), cell(std::min(steps[2], n)),
               cell(std::min(steps[3], n)),
               fmt::format("{:6.2f} [{:6.2f}]", s.model.mean_rmse_all(), s.model.mean_rmse_body()),
               std::isfinite(s.convergence_s) ? fmt::format("{:.2f}", s.convergence_s) : "-", 100.0 * s.coverage_2std,
               s.baselines.at("zero_velocity").rmse_all(n), s.baselines.at("constant_velocity").rmse_all(n),
               s.baselines.at("average_model").rmse_all(n));
  };
  for (const auto& s : r.segments) row(s);
  row(r.overall);
  print_mpjpe(r, steps);
  print_body(r, steps);
  if (r.overall.bounds.empty()) return;
  fmt::print("Hindsight bounds at {:.2f} s (not predictors: each segment's own mean cycle, from all its frames,\n"
             "read at the phase the filter reached / at the phase it forecast; and from its other cycles only,\n"
             "the target's own half-cycle either side left out, at the phase reached), all channels [body]\n",
             r.horizon_s);
  auto bound_row = [](const SegmentResult& s) {
    const int n = s.model.steps();
    auto cell = [&](const char* name) {
      const ErrorTable& b = s.bounds.at(name);
      return fmt::format("{:6.2f} [{:6.2f}]", b.rmse_all(n), b.rmse_body(n));
    };
    fmt::print("  {:<10} reached {}  forecast {}  other cycles {}  model {:6.2f}\n", s.name,
               cell("own_cycle_reached_phase"), cell("own_cycle_forecast_phase"),
               cell("own_other_cycles_reached_phase"), s.model.rmse_all(n));
  };
  for (const auto& s : r.segments) bound_row(s);
  bound_row(r.overall);
}


/// The estimator's settings: the preset, with --lambda over it.
EstimatorConfig estimator_config(const EvalArgs& a) {
  EstimatorConfig cfg = EstimatorConfig::preset(parse_preset(a.preset));
  if (a.lambda) cfg.forgetting = *a.lambda;
  return cfg;
}

/// The files as segments in the model's channel layout, at its rate (and at --stream-rate).
/// Files too short to score, with why.
using Skipped = std::vector<std::pair<std::string, std::string>>;

std::vector<Segment> load_segments(const EvalArgs& a, const Model& model, Skipped& skipped) {
  std::vector<Segment> segments;
  if (const std::string why = BodyForecaster::unavailable_because(model); !why.empty())
    spdlog::info("no 3D scores: {}", why);
  for (const auto& clip : load_trials(a.files, a.inputs)) {
    std::string why_no_3d;
    Segment segment = segment_of(clip, model, a.stream_rate_hz.value_or(0.0), &why_no_3d);
    if (const std::string why = too_short_to_score(model, segment.frames, a.horizon_s); !why.empty()) {
      spdlog::warn("{}: skipped, {}", clip.name, why);
      skipped.emplace_back(clip.name, why);
      continue;
    }
    if (!why_no_3d.empty() && BodyForecaster::unavailable_because(model).empty())
      spdlog::warn("{}: no 3D scores: {}", clip.name, why_no_3d);
    segments.push_back(std::move(segment));
  }
  return segments;
}

/// An output file opened for writing, or an Error naming it (a missing folder, no permission).
std::ofstream open_output(const std::filesystem::path& path) {
  std::ofstream out(path);
  if (!out) throw Error(path.string() + ": cannot open for writing");
  return out;
}

/// Close `out` and say so, or throw if anything failed to be written.
void finish_output(std::ofstream& out, const std::filesystem::path& path) {
  out.close();
  if (!out) throw Error(path.string() + ": write failed");
  spdlog::info("wrote {}", path.string());
}

void write_json(const EvalArgs& a, const EvalResult& r, const EvalOptions& opt, const Model& model,
                const Skipped& skipped) {
  nlohmann::ordered_json j;
  j["horizon_s"] = r.horizon_s;
  j["rate_hz"] = r.rate_hz;
  j["stream_rate_hz"] = opt.stream_rate_hz > 0.0 ? opt.stream_rate_hz : r.rate_hz;
  j["protocol"] = r.protocol;
  j["preset"] = a.preset;
  j["model"] = a.model.string();
  j["segments"] = nlohmann::ordered_json::array();
  for (const auto& s : r.segments) j["segments"].push_back(segment_json(s, opt.report_steps, model));
  j["overall"] = segment_json(r.overall, opt.report_steps, model);
  j["skipped"] = nlohmann::ordered_json::array();
  for (const auto& [file, why] : skipped) j["skipped"].push_back({{"file", file}, {"why", why}});
  std::ofstream out = open_output(*a.json);
  out << j.dump(2) << '\n';
  finish_output(out, *a.json);
}

/// Per-frame horizon errors, the stated sd and the coverage of every segment.
void write_errors_csv(const EvalResult& r, const std::filesystem::path& csv) {
  std::ofstream out = open_output(csv);
  out << "segment,t_s,model_rmse_deg,zero_velocity_rmse_deg,average_model_rmse_deg,model_sd_rms_deg,"
         "coverage_2std\n";
  for (const auto& s : r.segments)
    for (size_t i = 0; i < s.t_s.size(); ++i)
      out << s.name << ',' << s.t_s[i] << ',' << s.horizon_rmse[i] << ',' << s.horizon_rmse_zero[i] << ','
          << s.horizon_rmse_average[i] << ',' << s.horizon_sd_rms[i] << ',' << s.horizon_coverage[i] << '\n';
  finish_output(out, csv);
}

/// The traced channels' predicted and observed angles over time.
void write_joints_csv(const EvalResult& r, const std::filesystem::path& csv) {
  std::ofstream out = open_output(csv);
  out << "segment,channel,t_s,predicted_deg,observed_deg\n";
  for (const auto& s : r.segments)
    for (const auto& tr : s.traces)
      for (size_t i = 0; i < tr.t_s.size(); ++i)
        out << s.name << ',' << tr.channel << ',' << tr.t_s[i] << ',' << tr.predicted[i] << ',' << tr.observed[i] << '\n';
  finish_output(out, csv);
}

/// The body root's true path and the one forecast a horizon before, per scored frame.
void write_root_csv(const EvalResult& r, const std::filesystem::path& csv) {
  std::ofstream out = open_output(csv);
  out << "segment,up_axis,t_s,true_x_m,true_y_m,true_z_m,predicted_x_m,predicted_y_m,predicted_z_m\n";
  for (const auto& s : r.segments)
    for (size_t i = 0; i < s.root_trace.t_s.size(); ++i) {
      const Eigen::Vector3d &x = s.root_trace.true_m[i], &p = s.root_trace.predicted_m[i];
      out << s.name << ',' << s.body_up_axis << ',' << s.root_trace.t_s[i] << ',' << x(0) << ',' << x(1) << ',' << x(2) << ',' << p(0) << ','
          << p(1) << ',' << p(2) << '\n';
    }
  finish_output(out, csv);
}

/// Each ghost's joints: now, and the truth and the forecast at each step kept (the std
/// only at the horizon), with each joint's parent for the bones.
void write_ghost_csv(const EvalResult& r, const std::filesystem::path& csv) {
  std::ofstream out = open_output(csv);
  out << "segment,up_axis,at_s,kind,ahead_s,joint,name,parent,x_m,y_m,z_m,sd_x_m,sd_y_m,sd_z_m\n";
  for (const auto& s : r.segments)
    for (const BodyGhost& g : s.ghosts) {
      auto row = [&](const char* kind, double ahead, const Eigen::VectorXd& x, const Eigen::VectorXd* sd) {
        for (size_t p = 0; p < s.body_joints.size(); ++p) {
          const auto i = static_cast<Eigen::Index>(3 * p);
          out << s.name << ',' << s.body_up_axis << ',' << g.t_s << ',' << kind << ',' << ahead << ',' << p << ',' << s.body_joints[p] << ','
              << s.body_parents[p] << ',' << x(i) << ',' << x(i + 1) << ',' << x(i + 2);
          if (sd) out << ',' << (*sd)(i) << ',' << (*sd)(i + 1) << ',' << (*sd)(i + 2) << '\n';
          else out << ",,,\n";
        }
      };
      row("now", 0.0, g.now_m, nullptr);
      for (Eigen::Index k = 0; k < g.truth_m.cols(); ++k) {
        const bool horizon = k + 1 == g.truth_m.cols();
        row("true", g.ahead_s[static_cast<size_t>(k)], g.truth_m.col(k), nullptr);
        row("forecast", g.ahead_s[static_cast<size_t>(k)], g.forecast_m.col(k), horizon ? &g.sd_m : nullptr);
      }
    }
  finish_output(out, csv);
}

/// <stem>-<what><ext> beside `path`.
std::filesystem::path beside(const std::filesystem::path& path, const char* what, const char* ext) {
  return path.parent_path() / (path.stem().string() + "-" + what + ext);
}

/// The CSV files (--csv, or beside --plot for the plots) and the plots.
void write_series(const EvalArgs& a, const EvalResult& r) {
  // Beside --plot e.png: e.csv, e-joints.csv, e-root.csv, as its e-root.png.
  const std::filesystem::path csv = a.csv    ? *a.csv
                                    : a.plot ? std::filesystem::path(*a.plot).replace_extension(".csv")
                                             : std::filesystem::path();
  if (csv.empty()) return;
  write_errors_csv(r, csv);
  if (r.protocol != "online") return;
  write_joints_csv(r, beside(csv, "joints", ".csv"));
  const bool in_3d = std::any_of(r.segments.begin(), r.segments.end(), [](const auto& s) { return !s.body.empty(); });
  if (in_3d) {
    write_root_csv(r, beside(csv, "root", ".csv"));
    write_ghost_csv(r, beside(csv, "ghost", ".csv"));
  }
  if (!a.plot) return;
  draw_plot("errors", csv, *a.plot);
  draw_plot("joints", beside(csv, "joints", ".csv"), beside(*a.plot, "joints", ".png"));
  if (!in_3d) return;
  draw_plot("root", beside(csv, "root", ".csv"), beside(*a.plot, "root", ".png"));
  draw_plot("ghost", beside(csv, "ghost", ".csv"), beside(*a.plot, "ghost", ".png"));
}

void run_eval(const EvalArgs& a) {
  if (a.stream_rate_hz && a.protocol != "online") throw Error("eval: --stream-rate applies to the online protocol only");
  if (a.bounds && (a.protocol != "online" || a.stream_rate_hz))
    throw Error("eval: --bounds applies to the online protocol at the model's rate (no --stream-rate)");
  if (a.plot && a.protocol != "online") throw Error("--plot draws the on-line protocol's figures; use --protocol online");
  const auto model = std::make_shared<const Model>(load_model(a.model));
  const EstimatorConfig cfg = estimator_config(a);
  Skipped skipped;
  const std::vector<Segment> segments = load_segments(a, *model, skipped);
  if (segments.empty()) throw Error("eval: every file was skipped (too short to score), nothing to evaluate");
  EvalOptions opt;
  opt.horizon_s = a.horizon_s;
  opt.report_steps.clear();  // the steps of kStepKeys' times at the model's rate (30 Hz: 3 6 12 15)
  for (const char* key : kStepKeys)
    opt.report_steps.push_back(std::max(1, static_cast<int>(std::lround(std::stod(key) * model->rate_hz))));
  if (a.stream_rate_hz) opt.stream_rate_hz = *a.stream_rate_hz;
  opt.hindsight_bounds = a.bounds;
  opt.style_at_s = a.style_at_s;
  opt.ghost_at_s = a.ghost_at_s;
  if (const std::string why = StyleMatcher::unavailable_because(*model); a.style_at_s > 0 && !why.empty())
    spdlog::warn("no nearest training style: {}", why);
  spdlog::info("evaluating {} segments ({} protocol, preset {})", segments.size(), a.protocol, a.preset);
  const EvalResult r = a.protocol == "offline" ? evaluate_offline(model, segments, cfg, a.adapt_s)
                                               : evaluate_online(model, segments, cfg, opt);
  print_table(r, opt.report_steps, a.preset);
  print_styles(r, *model);
  if (a.json) write_json(a, r, opt, *model, skipped);
  write_series(a, r);
}
}  // namespace

void add_eval(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand("eval", "Forecast accuracy on motion trials (BVH or AMC) against zero-velocity, constant-velocity "
                                             "and average-model baselines.");
  cmd->footer(
      "online: the files are played back to back as one stream (no reset at the switches),\n"
      "a forecast every frame. Scored frames start 0.2 s into each file and end where the\n"
      "horizon still lies inside it.\n"
      "offline: each file is adapted on its first --adapt-s seconds by offline EM (EKF + RTS\n"
      "smoother) and predicted open loop to its end; 'mean' is over the whole prediction.\n"
      "Example (the paper's on-line protocol):\n"
      "  phasecast eval --model online.pcm 08_09.amc 35_18.amc 08_10.amc");
  cmd->add_option("--model,-m", args->model, "model file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--protocol", args->protocol, "online: one stream, a forecast every frame; offline: adapt on the "
                                                "first --adapt-s of each file, then predict it open loop")
      ->capture_default_str()
      ->check(CLI::IsMember({"online", "offline"}));
  cmd->add_option("--adapt-s", args->adapt_s, "offline: seconds of each file used for adaptation")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--preset", args->preset, "estimator preset: default or paper")
      ->capture_default_str()
      ->check(CLI::IsMember({"default", "paper"}));
  cmd->add_option("--horizon", args->horizon_s, "forecast horizon, seconds")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--lambda", args->lambda, "forgetting factor of the on-line EM, (0, 1]")->check(CLI::Range(1e-6, 1.0));
  cmd->add_option("--stream-rate", args->stream_rate_hz,
                  "online: feed the files at this many frames per second (a mocap system's rate; default the "
                  "model's); forecasts keep the model's step and are scored on the frames that fall on its grid")
      ->check(CLI::Range(1.0, 1000.0));
  cmd->add_flag("--bounds", args->bounds,
                "online: also score hindsight bounds, each segment's own mean cycle (from all its frames) at the "
                "phase the filter reached and at the phase it forecast, and from its other cycles only (each true "
                "frame's own half-cycle either side left out) at the phase reached: what knowing the person's "
                "cycle would give");
  cmd->add_option("--style-at", args->style_at_s,
                  "online: match each file to the nearest training style this many seconds into it (or at its "
                  "end), by the posture the stream has learned by then; 0: do not")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  add_motion_options(cmd, args->inputs);
  cmd->add_option("--json", args->json, "write the results as JSON");
  cmd->add_option("--csv", args->csv,
                  "write per-frame horizon errors as CSV (for plots): the model's and the baselines' RMSE, the "
                  "model's stated sd and its +-2 std coverage; joint traces beside it in <stem>-joints.csv");
  cmd->add_option("--plot", args->plot, "draw the 0.5 s error over time (like the paper's Fig. 4) to a PNG, "
                                        "and three joints' traces to <stem>-joints.png (plot_eval.py, matplotlib); "
                                        "in 3D also the root's path from above (<stem>-root.png) and the body with "
                                        "its forecast ghosts at --ghost-at (<stem>-ghost.png)");
  cmd->add_option("--ghost-at", args->ghost_at_s,
                  "online, in 3D: seconds into each file whose forecast ghosts the CSV and plot keep")
      ->capture_default_str()
      ->delimiter(',')
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("files", args->files, "trials: BVH or AMC files")->required()->check(CLI::ExistingFile);
  cmd->callback([args] { run_eval(*args); });
}

}  // namespace phasecast::cli
