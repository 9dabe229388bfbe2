#!/usr/bin/env bash
# The developer scripts in tools/ parse, answer --help, and tools/bench.sh runs the real
# benchmark and reports it (a short run: its figures are not judged here).
# Usage: test_scripts.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
root=$1
build=$2
for f in "$root"/tools/*.sh; do
  bash -n "$f" || { echo "FAIL: $f does not parse"; exit 1; }
done
"$root/tools/crossval.sh" --help | grep -q "Leave-one-subject-out" || { echo "FAIL: crossval.sh --help"; exit 1; }
out=$(BENCH_REPS=2 "$root/tools/bench.sh" "$build" -- --benchmark_filter='UpdateOnly')
echo "$out"
grep -Eq '^BM_UpdateOnly +[0-9.]+ us +[0-9.]+ us' <<<"$out" || { echo "FAIL: bench.sh reported no BM_UpdateOnly line"; exit 1; }
if "$root/tools/bench.sh" "$build/no-such-dir" >/dev/null 2>&1; then echo "FAIL: bench.sh ran without a build"; exit 1; fi
echo "OK"
