// Every recorded fuzz input (the seeds, and the regressions a fuzzer once found) through
// every target, in the normal suite: under its sanitizers, a crash, leak or undefined
// behaviour fails here without a fuzzing build.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "entries.h"

namespace phasecast::fuzz {
namespace {

namespace fs = std::filesystem;

std::vector<std::uint8_t> slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(FuzzInputs, EveryRecordedInputRunsCleanThroughEveryTarget) {
  const fs::path root = fs::path(PHASECAST_SOURCE_DIR) / "tests" / "fuzz";
  int inputs = 0;
  for (const char* set : {"corpus", "regressions"})
    for (const auto& entry : fs::recursive_directory_iterator(root / set)) {
      if (!entry.is_regular_file() || entry.path().filename() == "README.md") continue;
      const auto bytes = slurp(entry.path());
      for (const Target& t : kTargets) t.run(bytes.data(), bytes.size());
      ++inputs;
    }
  EXPECT_GE(inputs, 6) << "the recorded inputs are gone from " << root;
  // And the inputs that are hostile by construction.
  const std::vector<std::uint8_t> empty, byte{0xc1}, huge(1 << 20, 0x01);
  for (const auto* bytes : {&empty, &byte, &huge})
    for (const Target& t : kTargets) t.run(bytes->data(), bytes->size());
}

}  // namespace
}  // namespace phasecast::fuzz
