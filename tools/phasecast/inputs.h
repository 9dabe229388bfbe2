/// @file
/// Reading the motion files a command is given (train, eval, replay, inspect): AMC with
/// its ASF skeleton, or BVH, told apart by content rather than by name.
#pragma once

#include <CLI/CLI.hpp>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "phasecast/mocap.h"

namespace phasecast::cli {

/// What the files themselves do not say.
struct MotionInputs {
  std::optional<std::filesystem::path> asf;  ///< the skeleton of every AMC file (default <subject>.asf beside it)
  double amc_rate_hz = 120.0;                ///< AMC files state no rate (CMU: 120 Hz)
  double bvh_unit_m = 0.01;                  ///< BVH files state no length unit (usually centimetres)
};

/// --asf, --input-rate and --bvh-unit on `cmd`.
void add_motion_options(CLI::App* cmd, MotionInputs& inputs);

/// Metres per unit from "cm", "mm", "m", "in" or a number of metres; Error otherwise.
double length_unit_m(const std::string& text);

/// Paths from a list file: one per line, `#` comments and blank lines ignored,
/// relative paths taken relative to `base` (default: the list file's directory).
std::vector<std::filesystem::path> read_path_list(const std::filesystem::path& list,
                                                  const std::optional<std::filesystem::path>& base = {});

/// Whether the file is BVH (its first word is HIERARCHY).
bool is_bvh_file(const std::filesystem::path& path);

/// Parse every motion file: a BVH by itself, an AMC with its skeleton (each ASF parsed
/// once). A file of another kind (a skeleton, a model) is named as such. Logs progress.
std::vector<MotionClip> load_trials(const std::vector<std::filesystem::path>& files, const MotionInputs& inputs);

}  // namespace phasecast::cli
