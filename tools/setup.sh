#!/usr/bin/env bash
# phasecast set-up on Debian 12: install what is missing, build, and run a job.
#
#   tools/setup.sh demo   install + Release build + train and evaluate end to end
#   tools/setup.sh test   install + Debug (ASan/UBSan, -Werror) build + the whole test suite
#   tools/setup.sh deps   only install the missing Debian packages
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
  libcli11-dev libtomlplusplus-dev liblbfgspp-dev nlohmann-json3-dev zlib1g-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-numpy python3-matplotlib python3-zmq python3-msgpack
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

cmd=${1:-}
case "$cmd" in
  deps)
    install_deps
    ;;
  demo)
    install_deps
    dir=${BUILD_DIR:-build/release}
    configure_build "$dir" -DCMAKE_BUILD_TYPE=Release -DPHASECAST_BUILD_TESTS=OFF
    cli=$dir/tools/phasecast
    echo
    echo "== phasecast inspect config/default.pcm (the shipped default model) =="
    "$cli" inspect config/default.pcm
    if have_data; then
      cmu=$PHASECAST_DATA/cmu
      echo
      echo "== phasecast train: the paper's on-line training split (walks 08_02..08_08, runs 35_20..35_22; J = 4) =="
      "$cli" train --styles 4 --out "$dir/online.pcm" \
        "$cmu"/08/08_0{2,3,4,6,8}.amc "$cmu"/35/35_2{0,1,2}.amc
      echo
      echo "== phasecast eval: 08_09 -> 35_18 -> 08_10 played back to back, 0.5 s forecasts every frame =="
      "$cli" eval --model "$dir/online.pcm" --json "$dir/eval.json" --plot "$dir/eval.png" \
        "$cmu"/08/08_09.amc "$cmu"/35/35_18.amc "$cmu"/08/08_10.amc
      echo "setup: results in $dir/eval.json, plot in $dir/eval.png"
    else
      echo "setup: no CMU data at $PHASECAST_DATA/cmu; skipping training and evaluation"
    fi
    ;;
  test)
    install_deps
    dir=${BUILD_DIR:-build/debug-asan}
    configure_build "$dir" -DCMAKE_BUILD_TYPE=Debug -DPHASECAST_SANITIZE=ON -DPHASECAST_WERROR=ON
    have_data || echo "setup: WARNING: no CMU data at $PHASECAST_DATA/cmu: data tests will be skipped"
    cd "$dir"
    ctest --output-on-failure -j "$jobs" --timeout 600
    ;;
  *)
    sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac
