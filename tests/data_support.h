/// @file
/// Locating the CMU data for data tests: PHASECAST_DATA, else ../shared/data beside the
/// checkout. Tests call PHASECAST_REQUIRE_DATA() to skip visibly when it is absent.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace phasecast::test {

/// The rows of a tab-separated file after its header, each split into its cells.
inline std::vector<std::vector<std::string>> tsv_rows(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(in, line);  // the header
  while (std::getline(in, line)) {
    std::vector<std::string>& cells = rows.emplace_back();
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '\t')) cells.push_back(cell);
  }
  return rows;
}

inline std::filesystem::path data_root() {
  if (const char* env = std::getenv("PHASECAST_DATA"); env && *env) return env;
  return PHASECAST_DEFAULT_DATA;
}

inline std::filesystem::path cmu_dir() { return data_root() / "cmu"; }

inline bool have_cmu() { return std::filesystem::exists(cmu_dir() / "MANIFEST.tsv"); }

inline std::filesystem::path bandai_dir() { return data_root() / "bandai"; }

inline bool have_bandai() { return std::filesystem::exists(bandai_dir() / "MANIFEST.tsv"); }

#define PHASECAST_REQUIRE_BANDAI()                                                                   \
  do {                                                                                               \
    if (!::phasecast::test::have_bandai())                                                           \
      GTEST_SKIP() << "Bandai Namco data not found at " << ::phasecast::test::bandai_dir()           \
                   << " (set PHASECAST_DATA to the folder holding bandai/MANIFEST.tsv)";             \
  } while (0)

/// One take of bandai/MANIFEST.tsv.
struct BandaiTake {
  std::string file, motion, style, take;
  int frames = 0;
  double frame_time_s = 0;
};

/// bandai/MANIFEST.tsv: file motion style take frames frame_time_s sha256
inline std::vector<BandaiTake> bandai_manifest() {
  std::vector<BandaiTake> rows;
  for (const auto& f : tsv_rows(bandai_dir() / "MANIFEST.tsv"))
    if (f.size() >= 6) rows.push_back({f[0], f[1], f[2], f[3], std::stoi(f[4]), std::stod(f[5])});
  return rows;
}

#define PHASECAST_REQUIRE_DATA()                                                                     \
  do {                                                                                               \
    if (!::phasecast::test::have_cmu())                                                              \
      GTEST_SKIP() << "CMU data not found at " << ::phasecast::test::cmu_dir()                       \
                   << " (set PHASECAST_DATA to the folder holding cmu/MANIFEST.tsv)";                \
  } while (0)

struct ManifestRow {
  std::string subject, file, label;
  int frames_120hz = 0;
};

/// cmu/MANIFEST.tsv: subject file frames_120hz label ...
inline std::vector<ManifestRow> manifest() {
  std::vector<ManifestRow> rows;
  for (const auto& f : tsv_rows(cmu_dir() / "MANIFEST.tsv"))
    if (f.size() >= 4) rows.push_back({f[0], f[1], f[3], f[2].empty() ? 0 : std::stoi(f[2])});
  return rows;
}

inline std::filesystem::path trial_path(const std::string& name) {  // "08_01" -> cmu/08/08_01.amc
  return cmu_dir() / name.substr(0, name.find('_')) / (name + ".amc");
}

}  // namespace phasecast::test
