/// @file
/// Reading the AMC trials a command is given (shared by train and eval).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "phasecast/mocap.h"

namespace phasecast::cli {

/// Paths from a list file: one per line, `#` comments and blank lines ignored,
/// relative paths taken relative to `base` (default: the list file's directory).
std::vector<std::filesystem::path> read_path_list(const std::filesystem::path& list,
                                                  const std::optional<std::filesystem::path>& base = {});

/// Parse every AMC file with its skeleton (`asf` if given, else `<subject>.asf`
/// beside each file; each skeleton parsed once). Logs progress.
std::vector<MotionClip> load_trials(const std::vector<std::filesystem::path>& amc_files,
                                    const std::optional<std::filesystem::path>& asf, double rate_hz);

}  // namespace phasecast::cli
