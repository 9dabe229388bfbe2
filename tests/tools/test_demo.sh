#!/usr/bin/env bash
# tools/setup.sh demo-run on an existing build: the daemon serves the shipped default model,
# a synthetic walk-then-run is replayed into it in real time and listened to, and the daemon
# stops cleanly on SIGTERM. The CMU data is hidden so that it is the 6 s synthetic stream
# (the data path's train and eval are tested on their own).
# Usage: test_demo.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
root=$1
build=$2
log=$(mktemp)
trap 'rm -f "$log"' EXIT
view_port=$(/usr/bin/python3 "$root/tools/free_ports.py")
if ! BUILD_DIR=$build PHASECAST_DATA=/nonexistent PHASECAST_VIEW_HTTP=127.0.0.1:$view_port timeout 90 bash "$root/tools/setup.sh" demo-run >"$log" 2>&1; then
  cat "$log"
  echo "FAIL: tools/setup.sh demo-run exited non-zero"
  exit 1
fi
cat "$log"
expect() { grep -Eq "$1" "$log" || { echo "FAIL: no line matching '$1'"; exit 1; }; }
expect 'info replay: sent 360 frames on 1 stream\(s\)'
expect '^walker seq [0-9]+ t [0-9.]+ tracking phase'               # the live forecasts were printed
expect 'walker: 360 forecasts \(0 seq values skipped\), horizon RMSE [0-9.]+ deg vs zero velocity'
expect 'stopped after [0-9.]+ s: 360 pose messages in, 360 forecasts out, 0 dropped'
expect '^setup: phasecastd exited cleanly'
expect "^== live 3D view: open http://127.0.0.1:$view_port/"
echo "OK"
