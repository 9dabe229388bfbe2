#include "inputs.h"

#include <spdlog/spdlog.h>

#include <map>
#include <sstream>

#include "phasecast/error.h"

namespace phasecast::cli {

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

std::vector<MotionClip> load_trials(const std::vector<std::filesystem::path>& amc_files,
                                    const std::optional<std::filesystem::path>& asf, double rate_hz) {
  std::map<std::filesystem::path, AsfSkeleton> skeletons;
  std::vector<MotionClip> clips;
  for (const auto& amc : amc_files) {
    const std::filesystem::path skel_path = asf ? *asf : default_asf_for(amc);
    auto it = skeletons.find(skel_path);
    if (it == skeletons.end()) {
      if (!std::filesystem::exists(skel_path))
        throw Error(amc.string() + ": its skeleton " + skel_path.string() + " does not exist (give one with --asf)");
      it = skeletons.emplace(skel_path, parse_asf(skel_path)).first;
    }
    clips.push_back(parse_amc(amc, it->second, rate_hz));
    spdlog::debug("read {} ({} frames at {} Hz, {} joint channels)", amc.string(), clips.back().frames(), rate_hz,
                  clips.back().joint_channels.size());
  }
  return clips;
}

}  // namespace phasecast::cli
