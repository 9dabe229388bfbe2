// phasecast train: motion trials (AMC with its ASF, or BVH) -> model file (docs/algorithm.md, section 2).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <numbers>

#include "commands.h"
#include "inputs.h"
#include "phasecast/error.h"
#include "phasecast/training.h"

namespace phasecast::cli {

namespace {

struct TrainArgs {
  TrainOptions options;
  std::optional<double> rate_hz;
  MotionInputs inputs;
  std::filesystem::path out;
  std::optional<std::filesystem::path> list;
  std::optional<std::filesystem::path> list_base;
  std::vector<std::filesystem::path> files;
  bool no_map = false;
  bool file_angles = false;
};

void print_summary(const TrainReport& r, const Model& m, double seconds) {
  fmt::print("\nTrials ({} used of {}; phase 0 = {}):\n", m.training.size(), r.trials.size(), r.reference_trial);
  fmt::print("  {:<12} {:>7} {:>8} {:>7} {:>10} {:>10} {:>9}  {}\n", "trial", "frames", "period_s", "cycles", "shift_rad",
             "rmse_deg", "deglitch", "status");
  for (const auto& t : r.trials) {
    fmt::print("  {:<12} {:>7} {:>8.3f} {:>7} {:>10.3f} {:>10.3f} {:>9}  {}\n", t.name, t.frames, t.period_s, t.cycles,
               t.phase_shift_rad, t.rmse_deg, t.wraps_removed + t.jumps_removed,
               t.used ? "used" : "EXCLUDED: " + t.excluded_because);
  }
  fmt::print("\nSingular values:");
  for (Eigen::Index k = 0; k < r.singular_values.size(); ++k) fmt::print(" {:.4g}", r.singular_values(k));
  const double total = r.singular_values.squaredNorm();
  fmt::print("\nEnergy kept by J = {}: {:.6f}\n", m.style_count(),
             total > 0 ? r.singular_values.head(m.style_count()).squaredNorm() / total : 0.0);
  if (r.map_ran)
    fmt::print("MAP objective (negative log posterior): {:.6g} -> {:.6g} ({} L-BFGS iterations)\n", r.map.objective_before,
               r.map.objective_after, r.map.iterations);
  fmt::print("GP hyperparameters (b1 signal var, b2 inv length^2, b3 linear var, 1/b4 noise var):\n");
  for (size_t j = 0; j < r.gp_hyper.size(); ++j) {
    const auto& h = r.gp_hyper[j];
    fmt::print("  basis {}: {:.4g} {:.4g} {:.4g} {:.4g}  (log ML {:.6g})\n", j, h.signal_variance, h.inv_length_sq,
               h.linear_variance, 1.0 / h.noise_precision, r.gp_log_likelihood[j]);
  }
  fmt::print("Q: q_omega {:.4g} rad^2/s^3, q_phase {:.4g} rad^2/s; R: {:.3f} deg rms over {} channels\n", m.q_omega,
             m.q_phase, std::sqrt(m.r_deg2.mean()), m.channel_count());
  fmt::print("omega range {:.3f}..{:.3f} rad/s (periods {:.3f}..{:.3f} s); trained in {:.2f} s\n", m.omega_min, m.omega_max,
             2 * std::numbers::pi / m.omega_max, 2 * std::numbers::pi / m.omega_min, seconds);
}

bool all_bvh(const std::vector<std::filesystem::path>& files) {
  return std::all_of(files.begin(), files.end(), [](const auto& f) { return is_bvh_file(f); });
}

/// The BVH files' own rate (the first's) when every trial is BVH, else 60 Hz (CMU's 120 halved).
double default_rate_hz(const std::vector<std::filesystem::path>& files, const std::vector<MotionClip>& clips) {
  if (!all_bvh(files)) return 60.0;
  spdlog::info("training at the BVH files' own rate, {:g} Hz (choose another with --rate)", clips.front().rate_hz);
  return clips.front().rate_hz;
}

}  // namespace

void add_train(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand("train", "Train a model from motion trials (walks, runs): BVH, or AMC with its ASF.");
  cmd->footer(
      "A BVH file is known by its content (it starts with HIERARCHY). Each AMC file uses the\n"
      "skeleton <subject>.asf beside it unless --asf is given. The model learns every rotation\n"
      "channel below the root (BVH: below the root joint and its single-child descendants, e.g.\n"
      "a scene root and the hips), named <joint>.<dof> (Spine.rz), and records the first trial's\n"
      "skeleton. Trials that are not periodic (e.g. a kick) are reported and excluded.\n"
      "Examples:\n  phasecast train --styles 4 --out walk-run.pcm data/cmu/08/08_02.amc data/cmu/35/35_20.amc ...\n"
      "  phasecast train --styles 4 --out studio.pcm takes/*.bvh      (trains at the files' own rate)");
  cmd->add_option("--styles,-J", args->options.styles, "style components J")->capture_default_str()->check(CLI::Range(1, 64));
  cmd->add_option("--phases,-C", args->options.phases, "phases per cycle C")->capture_default_str()->check(CLI::Range(8, 4096));
  cmd->add_option("--rate", args->rate_hz,
                  "model frame rate, Hz; trials are resampled to it (default: the BVH files' own rate, or 60 Hz for AMC)")
      ->check(CLI::PositiveNumber);
  add_motion_options(cmd, args->inputs);
  cmd->add_option("--list", args->list, "file listing trial paths, one per line ('#' comments)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--list-base", args->list_base, "directory that relative --list paths start from (default: the list file's)")
      ->check(CLI::ExistingDirectory);
  cmd->add_flag("--no-map", args->no_map, "skip the MAP refinement (SVD factors only)");
  cmd->add_flag("--file-angles", args->file_angles,
                "BVH: learn the file's own Euler angles, not each joint's angles from its mean orientation");
  cmd->add_option("--map-iterations", args->options.map_iterations, "L-BFGS iteration limit of the MAP step")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--out,-o", args->out, "model file to write")->required();
  cmd->add_option("files", args->files, "trials: BVH or AMC files")->check(CLI::ExistingFile);
  cmd->callback([args] {
    std::vector<std::filesystem::path> files = args->files;
    if (args->list) {
      const auto listed = read_path_list(*args->list, args->list_base);
      files.insert(files.end(), listed.begin(), listed.end());
    }
    if (files.empty()) throw Error("train: no trials given (pass BVH or AMC files, or --list FILE)");
    const auto start = std::chrono::steady_clock::now();
    spdlog::info("reading {} trials", files.size());
    const auto clips = load_trials(files, args->inputs);
    args->options.rate_hz = args->rate_hz.value_or(default_rate_hz(files, clips));
    args->options.reference_angles = !args->file_angles && all_bvh(files);
    args->options.map_refinement = !args->no_map;
    TrainReport report;
    const Model model = train_model(clips, args->options, &report, [](const std::string& s) { spdlog::info("{}", s); });
    save_model(model, args->out);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    spdlog::info("wrote {} ({} channels, J = {}, C = {})", args->out.string(), model.channel_count(), model.style_count(),
                 model.phases);
    print_summary(report, model, seconds);
  });
}

}  // namespace phasecast::cli
