#!/usr/bin/env bash
# phasecast set-up on Debian 12: install what is missing, build, and run a job.
#
#   tools/setup.sh demo   install + Release build + phasecastd with a replayed stream and live forecasts,
#                         then the paper's evaluation (when the CMU data is present)
#   tools/setup.sh test   install + Debug (ASan/UBSan, -Werror) build + the whole test suite
#   tools/setup.sh deps   only install the missing Debian packages
#   tools/setup.sh demo-run   the demo's run alone, on an existing build (BUILD_DIR; the suite runs it)
#
# Environment: PHASECAST_DATA (default ../shared/data beside the checkout) holds cmu/;
# BUILD_DIR overrides the build directory; JOBS the parallel build jobs.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$here"
export PHASECAST_DATA=${PHASECAST_DATA:-$here/../shared/data}
jobs=${JOBS:-$(nproc)}

# Every package phasecast builds, tests or plots with (see README, "Dependencies").
packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libzmq3-dev cppzmq-dev libmsgpack-cxx-dev libspdlog-dev libfmt-dev
  libcli11-dev libtomlplusplus-dev liblbfgspp-dev libsleef-dev nlohmann-json3-dev zlib1g-dev
  libgtest-dev libgmock-dev libbenchmark-dev libsystemd-dev prometheus-cpp-dev
  libwebsocketpp-dev libasio-dev libjs-three chromium
  clang-14 libclang-rt-14-dev
  python3 python3-numpy python3-matplotlib python3-zmq python3-msgpack python3-pytest python3-venv python3-pip
)

install_deps() {
  local missing=()
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    echo "setup: all ${#packages[@]} Debian packages present"
    return
  fi
  echo "setup: installing ${missing[*]}"
  local sudo=()
  [ "$(id -u)" -eq 0 ] || sudo=(sudo)
  "${sudo[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

configure_build() {  # dir, cmake args...
  local dir=$1
  shift
  cmake -S . -B "$dir" -G Ninja "$@"
  cmake --build "$dir" -j "$jobs"
}

have_data() { [ -f "$PHASECAST_DATA/cmu/MANIFEST.tsv" ]; }

start_view() {  # cli, log: `phasecast view` in the background, its URL printed (PHASECAST_VIEW_HTTP moves it)
  local http=${PHASECAST_VIEW_HTTP:-127.0.0.1:8080}
  "$1" view --http "$http" --duration 300 >"$2" 2>&1 &
  view_pid=$!
  for _ in $(seq 30); do  # until it serves its page (bounded: 3 s)
    grep -q "view: http://" "$2" && break
    kill -0 $view_pid 2>/dev/null || break
    sleep 0.1
  done
  if grep -q "view: http://" "$2"; then
    echo "== live 3D view: open http://$http/ in a browser (it reconnects by itself when tools/setup.sh demo-run replays again) =="
  else
    echo "setup: the live view did not start (PHASECAST_VIEW_HTTP=ADDRESS:PORT picks another port); the demo goes on without it:"
    cat "$2"
    view_pid=
  fi
}

run_demo() {  # build dir: phasecastd + a replayed stream + listen, then the paper's evaluation
  local dir=$1
  cli=$dir/tools/phasecast
  daemon=$dir/daemon/phasecastd
  if [ ! -x "$cli" ] || [ ! -x "$daemon" ]; then
    echo "setup: no phasecast build in $dir (tools/setup.sh demo builds one; BUILD_DIR names another)" >&2
    exit 1
  fi
  echo
  if "$cli" ctl status --timeout 0.3 >/dev/null 2>&1; then  # the demo would talk to that one
    echo "setup: a phasecastd already answers on 127.0.0.1:5557; stop it first ('phasecast ctl status' shows it)" >&2
    exit 1
  fi
  echo "== phasecastd: serving the shipped default model (config/default.pcm) on 127.0.0.1:5555-5557 =="
  "$daemon" --log-level info --outputs angles,root,positions,positions_std &
  daemon_pid=$!
  view_pid=
  trap 'kill $daemon_pid $view_pid 2>/dev/null || true' EXIT
  for _ in $(seq 50); do  # until its control socket answers (bounded: 5 s)
    kill -0 $daemon_pid 2>/dev/null || break
    "$cli" ctl status --timeout 0.2 >/dev/null 2>&1 && break
    sleep 0.1
  done
  if ! kill -0 $daemon_pid 2>/dev/null; then
    echo "setup: phasecastd did not start (its message is above)" >&2
    exit 1
  fi
  if have_data; then
    cmu=$PHASECAST_DATA/cmu
    stream=("$cmu/08/08_09.amc" "$cmu/35/35_18.amc")
    echo "== replaying CMU 08_09 (walk) then 35_18 (run, another person) as stream 'walker', in real time =="
  else
    echo "setup: no CMU data at $PHASECAST_DATA/cmu: a synthetic walk that turns into a run instead"
    "$cli" synth --model config/default.pcm --style 08_02 --switch-at 3 --switch-style 35_20 \
      --duration 6 --out "$dir/walk-run.rec"
    stream=("$dir/walk-run.rec")
  fi
  start_view "$cli" "$dir/view.log"
  echo "== phasecast listen: every 6th forecast; knee/hip now -> predicted 0.5 s ahead, and the error of the"
  echo "   forecast that has just come due beside zero velocity (running RMSE in brackets) =="
  "$cli" listen --every 6 --joints rfemur.rx,rtibia.rx --idle-exit 1.5 --duration 60 &
  listen_pid=$!
  sleep 1
  "$cli" replay --stream walker "${stream[@]}"
  wait $listen_pid || true
  [ -z "$view_pid" ] || kill $view_pid 2>/dev/null || true
  echo
  echo "== stopping phasecastd (SIGTERM: flush, close, exit 0) =="
  kill -TERM $daemon_pid
  wait $daemon_pid && echo "setup: phasecastd exited cleanly"
  trap - EXIT
  if have_data; then
    echo
    echo "== phasecast eval: the paper's on-line protocol (train 08_02..08_08 + 35_20..22, J = 4; test 08_09 -> 35_18 -> 08_10) =="
    "$cli" train --styles 4 --out "$dir/online.pcm" \
      "$cmu"/08/08_0{2,3,4,6,8}.amc "$cmu"/35/35_2{0,1,2}.amc 2>/dev/null
    "$cli" eval --model "$dir/online.pcm" --json "$dir/eval.json" --plot "$dir/eval.png" \
      "$cmu"/08/08_09.amc "$cmu"/35/35_18.amc "$cmu"/08/08_10.amc
    echo "setup: results in $dir/eval.json, plots in $dir/eval.png and $dir/eval-joints.png"
  fi
}

cmd=${1:-}
case "$cmd" in
  deps)
    install_deps
    ;;
  demo)
    install_deps
    dir=${BUILD_DIR:-build/release}
    configure_build "$dir" -DCMAKE_BUILD_TYPE=Release -DPHASECAST_BUILD_TESTS=OFF
    run_demo "$dir"
    ;;
  demo-run)
    run_demo "${BUILD_DIR:-build/release}"
    ;;
  test)
    install_deps
    dir=${BUILD_DIR:-build/debug-asan}
    configure_build "$dir" -DCMAKE_BUILD_TYPE=Debug -DPHASECAST_SANITIZE=ON -DPHASECAST_WERROR=ON -DPHASECAST_UNITY_BUILD=ON
    have_data || echo "setup: WARNING: no CMU data at $PHASECAST_DATA/cmu: data tests will be skipped"
    cd "$dir"
    # One test more than cores: a third of the tests wait on processes and sockets (the
    # soak minute, the daemons' start-ups), and the cores would idle beside them.
    ctest --output-on-failure -j "$((jobs + 1))" --timeout 600
    ;;
  *)
    sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac
