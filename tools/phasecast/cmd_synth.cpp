// phasecast synth: a pose stream drawn from a trained model, for demos and tests on
// machines without motion-capture data.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <random>

#include "commands.h"
#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "phasecast/model.h"
#include "phasecast/reference_angles.h"
#include "wire.h"

namespace phasecast::cli {

namespace {

struct SynthArgs {
  std::filesystem::path model, out;
  std::string stream = "synth";
  std::string style = "mean";
  std::optional<double> period_s;
  double duration_s = 10.0;
  double noise_deg = 0.5;
  double drop = 0.0;
  std::optional<double> switch_at_s;
  std::string switch_style = "mean";
  std::optional<double> switch_period_s;
  unsigned seed = 1;
};

/// A style by training-trial name ("08_02") or "mean", with that trial's period.
std::pair<Eigen::VectorXd, double> style_of(const Model& m, const std::string& name) {
  double mean_period = 0.0;
  for (const auto& s : m.training)
    mean_period += s.period_s / static_cast<double>(m.training.size());
  if (name == "mean") return {m.mean_style, mean_period};
  std::string known;
  for (const auto& s : m.training) {
    if (s.trial == name) return {s.style, s.period_s};
    known += (known.empty() ? "" : ", ") + s.trial;
  }
  throw Error(fmt::format("style '{}' is not a training trial of the model (known: mean, {})", name,
                          known));
}

void run_synth(const SynthArgs& a) {
  const Model model = load_model(a.model);
  auto [style, period] = style_of(model, a.style);
  if (a.period_s) period = *a.period_s;
  auto [style2, period2] = style_of(model, a.switch_style);
  if (a.switch_period_s) period2 = *a.switch_period_s;

  std::mt19937 rng(a.seed);
  std::normal_distribution<double> noise(0.0, a.noise_deg);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  RecordingWriter out(a.out, model.channels);
  const ReferenceAngles angles = reference_angles_of(model);
  const double dt = 1.0 / model.rate_hz;
  const auto frames = static_cast<std::uint64_t>(std::llround(a.duration_s * model.rate_hz));
  double phi = 0.0;
  std::uint64_t written = 0;
  proto::PoseFrame f;
  f.stream = a.stream;
  for (std::uint64_t i = 0; i < frames; ++i) {
    const double t = static_cast<double>(i) * dt;
    const bool after = a.switch_at_s && t >= *a.switch_at_s;
    const Eigen::VectorXd& w = after ? style2 : style;
    const double omega = kTwoPi / (after ? period2 : period);
    if (i > 0) phi = std::fmod(phi + omega * dt, kTwoPi);
    // A frame lost upstream (seq skips); never the first or last, so the span is as asked.
    if (a.drop > 0 && i > 0 && i + 1 < frames && uniform(rng) < a.drop) continue;
    Eigen::VectorXd y = model.mean(phi, w);
    angles.to_file(y);  // a source sends its file's angles
    f.seq = i;
    f.t = t;
    f.q.resize(static_cast<std::size_t>(y.size()));
    for (Eigen::Index d = 0; d < y.size(); ++d)
      f.q[static_cast<std::size_t>(d)] = y[d] + noise(rng);
    out.write("pose", t, proto::pose_topic(f.stream), proto::encode_pose(f));
    ++written;
  }
  spdlog::info(
      "synth: wrote {} frames ({:.1f} s at {} Hz) of stream '{}' to {}: style {} period {:.3f} s{}",
      written, a.duration_s, model.rate_hz, a.stream, a.out.string(), a.style, period,
      a.switch_at_s ? fmt::format(", then from {:.2f} s style {} period {:.3f} s", *a.switch_at_s,
                                  a.switch_style, period2)
                    : "");
}

}  // namespace

void add_synth(CLI::App& app) {
  auto a = std::make_shared<SynthArgs>();
  CLI::App* cmd =
      app.add_subcommand("synth",
                         "Generate a pose stream from a trained model (chosen style, speed, "
                         "noise, an optional style/speed switch) as a recording for 'replay'.");
  cmd->footer(
      "Frames are the model's style-specific mean (eq. 12) at a phase advancing at 2 pi / period,\n"
      "plus white noise. Styles are named by training trial (see 'phasecast inspect') or 'mean'.\n"
      "Example, a walk that turns into a run after 5 s:\n"
      "  phasecast synth --model config/default.pcm --style 08_02 --switch-at 5 --switch-style "
      "35_20 --out walk-run.rec");
  cmd->add_option("--model,-m", a->model, "model file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out,-o", a->out, "recording to write")->required();
  cmd->add_option("--stream", a->stream, "stream id in the recording")->capture_default_str();
  cmd->add_option("--style", a->style, "training trial whose style to use, or 'mean'")
      ->capture_default_str();
  cmd->add_option("--period", a->period_s, "cycle period, seconds (default: that trial's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--duration", a->duration_s, "seconds")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--noise", a->noise_deg, "white noise sd, degrees")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--drop", a->drop, "probability that a frame is lost (seq skips)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.9));
  cmd->add_option("--switch-at", a->switch_at_s, "time of a style/speed switch, seconds")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--switch-style", a->switch_style, "style after the switch")
      ->capture_default_str();
  cmd->add_option("--switch-period", a->switch_period_s,
                  "period after the switch (default: that trial's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", a->seed, "noise seed")->capture_default_str();
  cmd->callback([a] { run_synth(*a); });
}

}  // namespace phasecast::cli
