#!/usr/bin/env bash
# The estimator benchmark on one pinned core, reported as the fastest and the median of
# many short repetitions in random order. A shared VM's neighbours add 10-50 % to any run at
# random (the same binary has read 5.3 and 7.6 us within the hour); noise only ever adds
# time, so the fastest repetitions are the code's own figure and the median is what a
# loaded host sees.
#
# Usage: tools/bench.sh [BUILD_DIR] [-- BENCHMARK ARGS...]
#   BUILD_DIR  a Release build with tests (default build; cmake -DCMAKE_BUILD_TYPE=Release)
#   e.g. tools/bench.sh build -- --benchmark_filter='UpdateAndForecast/4/64'
# Env: BENCH_CPU (core to pin, default the last), BENCH_REPS (repetitions, default 20).
set -euo pipefail
cd "$(dirname "$0")/.."
dir=build
if [[ $# -gt 0 && $1 != -- ]]; then dir=$1; shift; fi
[[ ${1:-} == -- ]] && shift
bench=$dir/tests/bench/phasecast_bench
[[ -x $bench ]] || { echo "bench.sh: $bench not built (a Release build with tests)" >&2; exit 1; }
cpu=${BENCH_CPU:-$(($(nproc) - 1))}
reps=${BENCH_REPS:-20}
out=$(mktemp)
trap 'rm -f "$out"' EXIT
taskset -c "$cpu" "$bench" --benchmark_repetitions="$reps" --benchmark_min_time=0.2 \
  --benchmark_enable_random_interleaving=true --benchmark_format=json "$@" > "$out"
python3 - "$out" "$cpu" "$reps" <<'PY'
import json, statistics, sys
data = json.load(open(sys.argv[1]))
runs = {}
for b in data["benchmarks"]:
    if b.get("run_type") != "iteration":
        continue
    runs.setdefault(b["run_name"], []).append((b["real_time"], b["time_unit"], b.get("label", "")))
print(f"core {sys.argv[2]}, {sys.argv[3]} repetitions each, random order ({data['context']['date']})")
print(f"{'benchmark':34} {'fastest':>10} {'median':>10}  label")
for name, r in runs.items():
    times = sorted(t for t, _, _ in r)
    unit, label = r[0][1], r[0][2]
    print(f"{name:34} {times[0]:8.2f} {unit} {statistics.median(times):8.2f} {unit}  {label}")
PY
