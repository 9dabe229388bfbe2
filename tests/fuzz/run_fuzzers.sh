#!/usr/bin/env bash
# Builds the libFuzzer targets with clang in their own tree and runs each for a few
# seconds (the suite's Fuzz.EveryTargetRunsCleanForItsTime). A crash fails it, with its input in
# BUILD/fuzz-artifacts/.
# Usage: run_fuzzers.sh SOURCE_DIR BUILD_DIR CLANGXX SECONDS
set -euo pipefail
src=$1 build=$2 clangxx=$3 seconds=$4
cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER="$clangxx" \
  -DPHASECAST_FUZZ=ON -DPHASECAST_FUZZ_SECONDS="$seconds" -DPHASECAST_UNITY_BUILD=ON >/dev/null
cmake --build "$build" --target phasecast_fuzzers
ctest --test-dir "$build" -L fuzz -j 2 --output-on-failure
