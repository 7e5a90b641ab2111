#!/usr/bin/env bash
# MoFusion Studio: set up a virtual environment, then launch the app or run the test suite.
#   bash scripts/setup.sh --launch [app args]   set up, then open the app on the bundled demo model and song
#   bash scripts/setup.sh --test [pytest args]  set up (with the X/GL/PortAudio libraries when root), run all tests
#   bash scripts/setup.sh                        set up only
# Environment:
#   MOFUSION_TORCH   pip requirement for torch (default "torch"; CI uses "torch==2.13.0", a local CPU build)
#   MOFUSION_VENV    where the environment goes (default .venv in the checkout)
#   MOFUSION_NO_APT  set to 1 to skip the apt-get step
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
VENV=${MOFUSION_VENV:-$ROOT/.venv}
TORCH_SPEC=${MOFUSION_TORCH:-torch}
MODE=${1:-}
[ $# -gt 0 ] && shift

SYSTEM_PACKAGES="xvfb xauth libgl1 libegl1 libgl1-mesa-dri libglib2.0-0 libfontconfig1 libdbus-1-3 \
libxcb-cursor0 libxcb-icccm4 libxcb-image0 libxcb-keysyms1 libxcb-randr0 libxcb-render-util0 \
libxcb-shape0 libxcb-xinerama0 libxcb-xkb1 libxkbcommon-x11-0 libportaudio2 ffmpeg"

install_system_packages() {
  [ "${MOFUSION_NO_APT:-0}" = 1 ] && return 0
  command -v apt-get >/dev/null 2>&1 || { echo "setup: no apt-get here; install Xvfb, Mesa GL, the libxcb-* libraries and PortAudio yourself"; return 0; }
  if [ "$(id -u)" != 0 ]; then
    echo "setup: not root, skipping apt-get; for the GUI tests install: $SYSTEM_PACKAGES"; return 0
  fi
  local missing=""
  for p in $SYSTEM_PACKAGES; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
  [ -z "$missing" ] && return 0
  echo "setup: apt-get install$missing"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null
}

make_venv() {
  if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
  fi
  local py="$VENV/bin/python"
  "$py" -m pip install -q --upgrade pip >/dev/null
  # torch first and pinned as asked, so the project's "torch>=..." is already satisfied afterwards
  "$py" -m pip install -q "$TORCH_SPEC"
  "$py" -m pip install -q -e ".[gui,test]"
}

case "$MODE" in
  --test)
    install_system_packages
    make_venv
    export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
    # pytest exits 5 when it collected no test: that is a failure here, never a pass. The tests run on two
    # pytest-xdist workers where the machine has two cores or more, each with one torch thread and its own display,
    # settings and numba cache (tests/conftest.py): one process took 10 min 52 s from a fresh clone on 2 cores, two
    # workers and the real-time tests after them 9 min 48 s. MOFUSION_TEST_WORKERS=N asks for N workers, 0 for one
    # process.
    cores=$(getconf _NPROCESSORS_ONLN 2>/dev/null || echo 1)
    workers=${MOFUSION_TEST_WORKERS:-$([ "$cores" -ge 2 ] && echo 2 || echo 0)}
    case " $* " in *" -m "*|*" -n "*) workers=0 ;; esac      # the caller's own selection or workers: one run
    if [ "$workers" = 0 ]; then exec "$VENV/bin/python" -m pytest "$@"; fi
    # the tests paced against a real audio device (marked realtime) run alone afterwards: beside a busy worker,
    # PulseAudio's null sink played a song at 0.62x the wall clock's rate
    par=0 rt=0
    "$VENV/bin/python" -m pytest -n "$workers" -m "not realtime" "$@" || par=$?
    # collected from their own files unless the caller named paths (the whole tree's collection costs 15-30 s)
    named=0
    for a in "$@"; do if [ -e "${a%%::*}" ]; then named=1; fi; done
    if [ "$named" = 1 ]; then
      "$VENV/bin/python" -m pytest -m realtime "$@" || rt=$?
    else
      mapfile -t rt_files < <(grep -rl --include='test_*.py' 'mark.realtime' tests)
      "$VENV/bin/python" -m pytest -m realtime "$@" "${rt_files[@]}" || rt=$?
    fi
    # 5 (no test collected) fails only when neither run found a test
    if [ "$par" = 5 ] && [ "$rt" = 5 ]; then exit 5; fi
    [ "$par" = 5 ] && par=0
    [ "$rt" = 5 ] && rt=0
    exit $(( par != 0 ? par : rt ))
    ;;
  --launch)
    make_venv
    export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
    exec "$VENV/bin/mofusion-gui" "$@"
    ;;
  "")
    make_venv
    echo "setup: ready; activate with: . $VENV/bin/activate"
    ;;
  *)
    echo "usage: bash scripts/setup.sh [--launch|--test] [args]" >&2; exit 2
    ;;
esac
