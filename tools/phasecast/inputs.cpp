#include "inputs.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "phasecast/bvh.h"
#include "phasecast/error.h"

namespace phasecast::cli {

void add_motion_options(CLI::App* cmd, MotionInputs& inputs) {
  cmd->add_option("--asf", inputs.asf, "skeleton for every AMC file (default <subject>.asf beside each)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--input-rate", inputs.amc_rate_hz, "capture rate of the AMC files, Hz (a BVH file states its own)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option_function<std::string>(
         "--bvh-unit", [&inputs](const std::string& s) { inputs.bvh_unit_m = length_unit_m(s); },
         "length unit of the BVH files: cm (default), mm, m, in, or metres per unit")
      ->type_name("UNIT");
}

double length_unit_m(const std::string& text) {
  static const std::map<std::string, double> kUnits{{"cm", 0.01}, {"mm", 0.001}, {"m", 1.0}, {"in", 0.0254}};
  if (auto it = kUnits.find(text); it != kUnits.end()) return it->second;
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size() && v > 0 && std::isfinite(v)) return v;
  } catch (const std::exception&) {
  }
  throw Error("length unit '" + text + "' is not cm, mm, m, in or a positive number of metres");
}

std::vector<std::filesystem::path> read_path_list(const std::filesystem::path& list,
                                                  const std::optional<std::filesystem::path>& base) {
  const std::string text = read_text_file(list);
  std::vector<std::filesystem::path> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) continue;
    const auto last = line.find_last_not_of(" \t\r");
    std::filesystem::path p = line.substr(first, last - first + 1);
    out.push_back(p.is_relative() ? base.value_or(list.parent_path()) / p : p);
  }
  return out;
}

bool is_bvh_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string head(64, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  return is_bvh_text(head);
}

namespace {

/// An AMC file must hold frames: a skeleton or a model given in its place is named.
void refuse_other_kinds(const std::filesystem::path& path, const std::string& text) {
  if (text.find(":bonedata") != std::string::npos)
    throw Error(path.string() + ": is an ASF skeleton, not a motion (give a skeleton with --asf)");
  if (text.find("phasecast-model") != std::string::npos && text.find(":FULLY-SPECIFIED") == std::string::npos)
    throw Error(path.string() + ": is a phasecast model, not a motion file");
}

}  // namespace

std::vector<MotionClip> load_trials(const std::vector<std::filesystem::path>& files, const MotionInputs& inputs) {
  std::map<std::filesystem::path, AsfSkeleton> skeletons;
  std::vector<MotionClip> clips;
  for (const auto& file : files) {
    const std::string text = read_text_file(file);
    if (is_bvh_text(text)) {
      clips.push_back(motion_clip(parse_bvh_text(text, file.string(), BvhUnits{inputs.bvh_unit_m}), file.stem().string()));
    } else {
      refuse_other_kinds(file, text);
      const std::filesystem::path skel_path = inputs.asf ? *inputs.asf : default_asf_for(file);
      auto it = skeletons.find(skel_path);
      if (it == skeletons.end()) {
        if (!std::filesystem::exists(skel_path))
          throw Error(file.string() + ": its skeleton " + skel_path.string() +
                      " does not exist (give one with --asf; a BVH file starts with HIERARCHY)");
        it = skeletons.emplace(skel_path, parse_asf(skel_path)).first;
      }
      clips.push_back(parse_amc_text(text, file.string(), it->second, inputs.amc_rate_hz));
    }
    spdlog::debug("read {} ({} frames at {:g} Hz, {} joint channels)", file.string(), clips.back().frames(),
                  clips.back().rate_hz, clips.back().joint_channels.size());
  }
  return clips;
}

}  // namespace phasecast::cli
