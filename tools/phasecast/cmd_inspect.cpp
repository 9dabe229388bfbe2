// phasecast inspect: everything a model file holds, for people (text) and programs (JSON).
#include <fmt/format.h>

#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>

#include "commands.h"
#include "phasecast/model.h"

namespace phasecast::cli {

namespace {

std::vector<double> to_std(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

std::vector<std::vector<double>> rows_of(const Eigen::MatrixXd& m) {
  std::vector<std::vector<double>> out;
  for (Eigen::Index r = 0; r < m.rows(); ++r) out.push_back(to_std(m.row(r).transpose()));
  return out;
}

nlohmann::ordered_json to_json(const Model& m, bool weights) {
  nlohmann::ordered_json j;
  j["format_version"] = Model::kFormatVersion;
  j["crc32"] = fmt::format("{:08x}", m.crc32);
  j["producer"] = m.producer;
  j["rate_hz"] = m.rate_hz;
  j["phases"] = m.phases;
  j["styles"] = m.style_count();
  j["channel_count"] = m.channel_count();
  j["channels"] = m.channels;
  j["singular_values"] = to_std(m.singular_values);
  j["mean_style"] = to_std(m.mean_style);
  j["training"] = nlohmann::ordered_json::array();
  for (const auto& t : m.training)
    j["training"].push_back({{"trial", t.trial},
                             {"period_s", t.period_s},
                             {"phase_shift_rad", t.phase_shift},
                             {"rmse_deg", t.rmse_deg},
                             {"style", to_std(t.style)}});
  j["bases"] = nlohmann::ordered_json::array();
  for (const auto& b : m.bases) {
    nlohmann::ordered_json jb{{"hyper",
                               {{"b1_signal_variance", b.hyper().signal_variance},
                                {"b2_inv_length_sq", b.hyper().inv_length_sq},
                                {"b3_linear_variance", b.hyper().linear_variance},
                                {"b4_noise_precision", b.hyper().noise_precision}}},
                              {"weights_shape", {b.weights().rows(), b.weights().cols()}}};
    if (weights) jb["weights"] = rows_of(b.weights());
    j["bases"].push_back(std::move(jb));
  }
  j["q_omega_rad2_per_s3"] = m.q_omega;
  j["q_phase_rad2_per_s"] = m.q_phase;
  j["r_deg2"] = to_std(m.r_deg2);
  j["omega_range_rad_per_s"] = {m.omega_min, m.omega_max};
  return j;
}

void print_text(const Model& m) {
  fmt::print("phasecast model (format {}, crc32 {:08x}, by {})\n", Model::kFormatVersion, m.crc32, m.producer);
  fmt::print("  rate {} Hz, C = {} phases, J = {} styles, D = {} channels\n", m.rate_hz, m.phases, m.style_count(),
             m.channel_count());
  fmt::print("  omega {:.3f}..{:.3f} rad/s (periods {:.3f}..{:.3f} s)\n", m.omega_min, m.omega_max,
             2 * std::numbers::pi / m.omega_max, 2 * std::numbers::pi / m.omega_min);
  fmt::print("  Q: q_omega {:.4g} rad^2/s^3, q_phase {:.4g} rad^2/s\n", m.q_omega, m.q_phase);
  fmt::print("singular values:");
  for (Eigen::Index k = 0; k < m.singular_values.size(); ++k) fmt::print(" {:.4g}", m.singular_values(k));
  fmt::print("\nmean style:");
  for (Eigen::Index k = 0; k < m.mean_style.size(); ++k) fmt::print(" {:.4g}", m.mean_style(k));
  fmt::print("\ntraining styles:\n  {:<12} {:>8} {:>9} {:>8}  style\n", "trial", "period_s", "shift_rad", "rmse_deg");
  for (const auto& t : m.training) {
    fmt::print("  {:<12} {:>8.3f} {:>9.3f} {:>8.3f} ", t.trial, t.period_s, t.phase_shift, t.rmse_deg);
    for (Eigen::Index k = 0; k < t.style.size(); ++k) fmt::print(" {:.4g}", t.style(k));
    fmt::print("\n");
  }
  fmt::print("GP bases (b1 signal var, b2 inv length^2, b3 linear var, 1/b4 noise var):\n");
  for (int j = 0; j < m.style_count(); ++j) {
    const auto& h = m.bases[static_cast<size_t>(j)].hyper();
    fmt::print("  {}: {:.4g} {:.4g} {:.4g} {:.4g}\n", j, h.signal_variance, h.inv_length_sq, h.linear_variance,
               1.0 / h.noise_precision);
  }
  fmt::print("channels and observation noise R (deg rms):\n");
  for (int d = 0; d < m.channel_count(); ++d)
    fmt::print("  {:>2} {:<16} {:7.3f}{}", d, m.channels[static_cast<size_t>(d)], std::sqrt(m.r_deg2(d)),
               d % 3 == 2 || d + 1 == m.channel_count() ? "\n" : "   ");
}

}  // namespace

void add_inspect(CLI::App& app) {
  struct Args {
    std::filesystem::path model;
    bool json = false;
    bool weights = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("inspect", "Show what a model file holds (text, or JSON with --json).");
  cmd->add_option("model", args->model, "model file")->required()->check(CLI::ExistingFile);
  cmd->add_flag("--json", args->json, "print JSON (stable keys, for other tools)");
  cmd->add_flag("--weights", args->weights, "with --json: include the GP weights K^-1 Y (C x D per basis)");
  cmd->callback([args] {
    const Model m = load_model(args->model);
    if (args->json) fmt::print("{}\n", to_json(m, args->weights).dump(2));
    else print_text(m);
  });
}

}  // namespace phasecast::cli
