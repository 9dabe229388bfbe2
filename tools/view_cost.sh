#!/usr/bin/env bash
# What the live view costs, and what a browser draws: phasecastd publishing every position
# with its std, loaded by `phasecast loadgen`, in runs that alternate between no view and
# `phasecast view` with a headless Chromium on its page (SwiftShader: WebGL in software,
# as on a machine without a GPU). Each run reports the daemon's CPU, the bridge's (in all
# and per stream), the states the page received, drew and skipped per second (over 6 s
# while every stream sends), what the bridge dropped for it, how far behind the bridge the
# last second's drawn states were at most and the frames it rendered in that second, and
# the forecasts' p99 as loadgen sees them.
#
# The daemon publishes STEPS steps over the horizon (5, 0.1 s apart: what the view draws;
# 0: every frame's, 30). WINDOW "none" runs the bridge with no browser on its page: the
# daemon's CPU then shows what one more subscriber costs it, apart from a browser's
# drawing on the same cores.
#
# Usage: tools/view_cost.sh [BUILD_DIR] [STREAMS] [RUNS] [STEPS] [WINDOW]   (defaults: build 10 3 5 1280,800)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build} streams=${2:-10} runs=${3:-3} steps=${4:-5} window=${5:-1280,800}
chromium=$(command -v chromium || command -v chromium-browser || true)
[[ -n $chromium ]] || { echo "view_cost: needs Debian's chromium (tools/setup.sh deps)" >&2; exit 1; }
work=$(mktemp -d)
pids=()
trap 'kill "${pids[@]}" 2>/dev/null; wait 2>/dev/null; rm -rf "$work"' EXIT
read -r pose forecast control http < <(/usr/bin/python3 tools/free_ports.py 4)
pose=tcp://127.0.0.1:$pose forecast=tcp://127.0.0.1:$forecast control=tcp://127.0.0.1:$control http=127.0.0.1:$http
endpoints=(--forecast-endpoint "$forecast" --control-endpoint "$control")
"$dir/daemon/phasecastd" --outputs angles,root,positions,positions_std --steps "$steps" --pose-endpoint "$pose" "${endpoints[@]}" \
  >"$work/daemon.log" 2>&1 &
daemon=$!
pids+=("$daemon")
for _ in $(seq 50); do "$dir/tools/phasecast" ctl status --timeout 0.2 --control-endpoint "$control" >/dev/null 2>&1 && break; sleep 0.1; done
cpu_s() {  # pids...: their utime + stime and their reaped children's, in seconds (clock ticks of 10 ms)
  local total=0
  for p in "$@"; do total=$(awk -v t="$total" '{print t + ($14 + $15 + $16 + $17) / 100}' "/proc/$p/stat" 2>/dev/null || echo "$total"); done
  echo "$total"
}
tree() { echo "$1" $(pgrep -P "$1" | while read -r c; do tree "$c"; done); }  # a process and its descendants
stats() { /usr/bin/python3 -c 'import sys, urllib.request; sys.stdout.write(urllib.request.urlopen(sys.argv[1], timeout=5).read().decode())' \
  "http://$http/stats"; }
echo "view   daemon_cpu_s   bridge_cpu_s   bridge_%core   a_stream_%core   browser_cpu_s   drawn_/s   received_/s   skipped_/s   dropped   lag_ms   fps   p99_ms"
for run in $(seq "$runs"); do
  for view in off on; do
    view_pids=() browser=()
    if [[ $view == on ]]; then
      "$dir/tools/phasecast" view --http "$http" "${endpoints[@]}" >"$work/view.log" 2>&1 &
      view_pids=($!)
      pids+=("$!")
      for _ in $(seq 50); do stats >/dev/null 2>&1 && break; sleep 0.1; done
    fi
    if [[ $view == on && $window != none ]]; then
      "$chromium" --headless --no-sandbox --disable-gpu --use-gl=swiftshader --enable-unsafe-swiftshader \
        --window-size="$window" --force-device-scale-factor=1 --no-first-run --mute-audio \
        --user-data-dir="$work/chromium-$run" "http://$http/" >"$work/chromium.log" 2>&1 &
      browser=($!)
      pids+=("$!")
      sleep 4  # the page loaded and connected
    fi
    browser_tree() { [[ ${#browser[@]} -eq 0 ]] || tree "${browser[0]}"; }
    before_daemon=$(cpu_s "$daemon") before_view=$(cpu_s "${view_pids[@]}") before_browser=$(cpu_s $(browser_tree))
    [[ $view == on ]] && stats >"$work/before.json"
    "$dir/tools/phasecast" loadgen --model config/default.pcm --streams "$streams" --duration 10 --warmup 2 \
      --pose-endpoint "$pose" "${endpoints[@]}" --json "$work/run.json" >/dev/null 2>&1 &
    load=$!
    # The page's rates between two of its reports while every stream sends (loadgen's 12 s
    # include its connecting and its last frames' drain).
    sleep 3
    [[ $view == on ]] && stats >"$work/first.json"
    sleep 6
    [[ $view == on ]] && stats >"$work/mid.json"  # and its lag and frames then
    wait "$load"
    after_daemon=$(cpu_s "$daemon") after_view=$(cpu_s "${view_pids[@]}") after_browser=$(cpu_s $(browser_tree))
    [[ $view == on ]] && stats >"$work/after.json"
    /usr/bin/python3 - "$work" "$view" "$streams" 12 "$before_daemon" "$after_daemon" "$before_view" \
      "$after_view" "$before_browser" "$after_browser" <<'PY'
import json, sys
work, view, streams, elapsed = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
daemon, bridge, browser = (float(sys.argv[i + 1]) - float(sys.argv[i]) for i in (5, 7, 9))  # over loadgen's 12 s
p99 = json.load(open(f"{work}/run.json"))[-1]["latency_ms"]["p99"]
if view == "off":
    print(f"off    {daemon:>12.2f}   {'-':>12}   {'-':>12}   {'-':>14}   {'-':>13}   {'-':>8}   {'-':>11}   {'-':>10}   {'-':>7}   {'-':>6}   {'-':>3}   {p99:>6.2f}")
    sys.exit()
bridge_columns = f"on     {daemon:>12.2f}   {bridge:>12.2f}   {100 * bridge / elapsed:>12.1f}   {100 * bridge / elapsed / streams:>14.2f}   "
if not json.load(open(f"{work}/mid.json"))["browsers"]:  # the bridge alone (WINDOW none)
    print(bridge_columns + f"{'-':>13}   {'-':>8}   {'-':>11}   {'-':>10}   {'-':>7}   {'-':>6}   {'-':>3}   {p99:>6.2f}")
    sys.exit()
page = lambda name: json.load(open(f"{work}/{name}.json"))["browsers"][0]
b, a = page("first"), page("mid")
page_s = (a["page"]["clock_ms"] - b["page"]["clock_ms"]) / 1000  # between the page's own reports
drawn = (a["page"]["drawn"] - b["page"]["drawn"]) / page_s
received = (a["page"]["received"] - b["page"]["received"]) / page_s
skipped = (a["page"]["skipped"] - b["page"]["skipped"]) / page_s
print(bridge_columns + f"{browser:>13.2f}   {drawn:>8.1f}   {received:>11.1f}   {skipped:>10.1f}   "
      f"{page('after')['dropped'] - page('before')['dropped']:>7}   {page('mid')['page']['lag_ms']:>6}   {page('mid')['page']['fps']:>3}   {p99:>6.2f}")
PY
    if [[ $view == on ]]; then kill "${browser[@]}" "${view_pids[0]}" 2>/dev/null; wait "${browser[@]}" "${view_pids[0]}" 2>/dev/null || true; fi
  done
done
