// One libFuzzer binary per target: PHASECAST_FUZZ_TARGET names the entry (entries.h).
#include "entries.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  phasecast::fuzz::PHASECAST_FUZZ_TARGET(data, size);
  return 0;
}
