#!/usr/bin/env bash
# What scraping /metrics costs the hot path: phasecastd with its metrics page on, loaded by
# `phasecast loadgen`, in runs that alternate between no scrape and a scrape every 0.1 s
# (150x Prometheus's usual 15 s). Each run reports the hot path's mean time per frame and
# its share of frames beyond 100 us (the daemon's own histogram, read before and after the
# run), the daemon's CPU, and the forecasts' p99 as loadgen sees them.
#
# Usage: tools/metrics_cost.sh [BUILD_DIR] [STREAMS] [RUNS]   (defaults: build 100 3)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build} streams=${2:-100} runs=${3:-3}
work=$(mktemp -d)
daemon=
trap '[[ -n $daemon ]] && kill "$daemon" 2>/dev/null; wait 2>/dev/null; rm -rf "$work"' EXIT
read -r pose forecast control metrics < <(/usr/bin/python3 tools/free_ports.py 4)
pose=tcp://127.0.0.1:$pose forecast=tcp://127.0.0.1:$forecast control=tcp://127.0.0.1:$control metrics=127.0.0.1:$metrics
printf '[metrics]\nendpoint = "%s"\n' "$metrics" >"$work/d.toml"
"$dir/daemon/phasecastd" --config "$work/d.toml" --pose-endpoint "$pose" --forecast-endpoint "$forecast" \
  --control-endpoint "$control" >"$work/daemon.log" 2>&1 &
daemon=$!
page() { /usr/bin/python3 -c 'import sys, urllib.request; sys.stdout.write(urllib.request.urlopen(sys.argv[1], timeout=5).read().decode())' \
  "http://$metrics/metrics"; }
for _ in $(seq 100); do page >/dev/null 2>&1 && break; sleep 0.1; done
cpu_s() { awk '{print ($14 + $15) / 100}' "/proc/$daemon/stat"; }  # utime + stime, clock ticks of 10 ms
# A scrape every 0.1 s by one Python process (a process a scrape, curl's say, costs more
# CPU than the daemon's answer, and would be measured instead of the page). It prints a
# line per scrape.
scrape_loop() {
  exec /usr/bin/python3 -u -c '
import sys, time, urllib.request
url = sys.argv[1]
while True:
    if b"phasecast_uptime_seconds" in urllib.request.urlopen(url, timeout=5).read():
        print("x")
    time.sleep(0.1)' "http://$metrics/metrics"
}
echo "scrape   hot_path_us   over_100us   daemon_cpu_s   p99_ms   lost   scrapes"
for run in $(seq "$runs"); do
  for scrape in off on; do
    scraper=
    if [[ $scrape == on ]]; then
      scrape_loop >"$work/scrapes" &
      scraper=$!
    fi
    page >"$work/before.prom"
    before=$(cpu_s)
    "$dir/tools/phasecast" loadgen --model config/default.pcm --streams "$streams" --duration 10 --warmup 2 \
      --pose-endpoint "$pose" --forecast-endpoint "$forecast" --control-endpoint "$control" \
      --json "$work/run.json" >/dev/null 2>&1
    after=$(cpu_s)
    page >"$work/after.prom"
    count=0
    if [[ -n $scraper ]]; then kill "$scraper"; wait "$scraper" 2>/dev/null || true; count=$(wc -l <"$work/scrapes"); fi
    /usr/bin/python3 - "$work" "$scrape" "$before" "$after" "$count" <<'PY'
import json, sys
work, scrape, before, after, count = sys.argv[1:]
r = json.load(open(f"{work}/run.json"))[-1]
def histogram(path):
    h = {}
    for line in open(path):
        if line.startswith("phasecast_frame_seconds"):
            name, value = line.rsplit(" ", 1)
            h[name] = float(value)
    return h
b, a = histogram(f"{work}/before.prom"), histogram(f"{work}/after.prom")
d = lambda k: a[k] - b[k]
frames = d("phasecast_frame_seconds_count")
mean_us = 1e6 * d("phasecast_frame_seconds_sum") / frames
over = 1 - d('phasecast_frame_seconds_bucket{le="0.0001"}') / frames
print(f"{scrape:<8} {mean_us:>11.1f} {100 * over:>11.2f}% {float(after) - float(before):>14.2f} "
      f"{r['latency_ms']['p99']:>8.2f} {r['lost']:>6} {count:>9}")
PY
  done
done
