#!/usr/bin/env bash
# A user's session on a screen of one size, driven by xdotool, for docs/screenshots/window_WxH.png: launch the
# app on the bundled model and song, Generate (Ctrl+Return), six seconds on (Shift+Right x 6), K (a keyframe and
# its live resample), then a picture of the whole screen.
#   bash scripts/user_session_screenshots.sh 1280 720 docs/screenshots/window_1280x720.png
# Needs Xvfb, xdotool and ImageMagick's import; GEN_WAIT / EDIT_WAIT (seconds) for slower machines.
set -euo pipefail
W=$1; H=$2; OUT=$(realpath -m "$3"); D=${SHOT_DISPLAY:-:79}
cd "$(dirname "$0")/.."
VENV=${MOFUSION_VENV:-.venv}
Xvfb "$D" -screen 0 "${W}x${H}x24" >/dev/null 2>&1 & XV=$!
HOME_DIR=$(mktemp -d)
trap 'kill $XV 2>/dev/null; rm -rf "$HOME_DIR"' EXIT
sleep 2
export DISPLAY=$D
HOME=$HOME_DIR MOFUSION_THREADS=${MOFUSION_THREADS:-1} "$VENV/bin/python" -m mofusion_gui.app --no-recovery \
  >"$HOME_DIR/app.log" 2>&1 & APP=$!
for _ in $(seq 60); do xdotool search --name "MoFusion Studio" >/dev/null 2>&1 && break; sleep 1; done
sleep 12
for wid in $(xdotool search --name "MoFusion Studio"); do xdotool windowfocus "$wid" 2>/dev/null || true; done
xdotool key ctrl+Return
sleep "${GEN_WAIT:-45}"
for _ in 1 2 3 4 5 6; do xdotool key shift+Right; done
sleep 1
xdotool key k
sleep "${EDIT_WAIT:-12}"
import -window root "$OUT"
kill "$APP"
wait "$APP" 2>/dev/null || true
echo "wrote $OUT"
