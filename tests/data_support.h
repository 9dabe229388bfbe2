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

inline std::vector<BandaiTake> bandai_manifest() {
  std::ifstream in(bandai_dir() / "MANIFEST.tsv");
  std::vector<BandaiTake> rows;
  std::string line;
  std::getline(in, line);  // header: file motion style take frames frame_time_s sha256
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '\t')) f.push_back(cell);
    if (f.size() < 6) continue;
    rows.push_back({f[0], f[1], f[2], f[3], std::stoi(f[4]), std::stod(f[5])});
  }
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

inline std::vector<ManifestRow> manifest() {
  std::ifstream in(cmu_dir() / "MANIFEST.tsv");
  std::vector<ManifestRow> rows;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '\t')) f.push_back(cell);
    if (f.size() < 4) continue;
    ManifestRow r{f[0], f[1], f[3], f[2].empty() ? 0 : std::stoi(f[2])};
    rows.push_back(r);
  }
  return rows;
}

inline std::filesystem::path trial_path(const std::string& name) {  // "08_01" -> cmu/08/08_01.amc
  return cmu_dir() / name.substr(0, name.find('_')) / (name + ".amc");
}

}  // namespace phasecast::test
