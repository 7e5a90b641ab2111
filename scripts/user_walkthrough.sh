#!/usr/bin/env bash
# A new user's walk-through on a screen of one size, driven by xdotool under Xvfb, with screenshots of each step:
#   1. a dance on a song the model never heard (--audio), an autosave, then kill -9;
#   2. a launch without arguments (the demo song loads) and its restore offer, Yes: the dance comes back with its
#      own song, the timeline framed on it; saved as a project (Ctrl+Shift+S), then Quit (Ctrl+Q);
#   3. the next launch offers nothing; File > Open project (Ctrl+Shift+O): the project, its song, its dance framed;
#   4. File > Export > MP4 with music: the export dialog, 720p without overlays; ffprobe reads the file back.
#   bash scripts/user_walkthrough.sh 1280 720 walkthrough_1280x720
# Writes NN_step.png, each launch's log and walkthrough.txt (what was checked) in the folder given.
# Needs Xvfb, xdotool, ImageMagick's import and ffprobe. SONG (default: a Sectoid song from ../shared/data),
# SONG_WAIT / GEN_WAIT / EXPORT_WAIT (seconds) for slower machines.
set -euo pipefail
W=$1; H=$2; OUT=$(realpath -m "$3"); D=${SHOT_DISPLAY:-:78}
cd "$(dirname "$0")/.."
VENV=${MOFUSION_VENV:-.venv}
SONG=$(realpath "${SONG:-../shared/data/music/sectoid/war_of_freedom/mix.ogg}")
SONG_WAIT=${SONG_WAIT:-40}
mkdir -p "$OUT"
rm -f "$OUT"/[0-9][0-9]_*.png "$OUT"/app_*.log "$OUT"/walkthrough.*
HOME_DIR=$(mktemp -d)
AUTOSAVE="$HOME_DIR/.local/state/mofusion/autosave"
Xvfb "$D" -screen 0 "${W}x${H}x24" >/dev/null 2>&1 & XV=$!
APP=
trap '[ -n "$APP" ] && kill -9 "$APP" 2>/dev/null; kill $XV 2>/dev/null; rm -rf "$HOME_DIR"' EXIT
sleep 2
export DISPLAY=$D
NOTE="$OUT/walkthrough.txt"

say() { echo "$*" | tee -a "$NOTE"; }
shot() { import -window root "$OUT/$1.png"; say "screenshot $1.png"; }
windows() { xdotool search --name "$1" 2>/dev/null || true; }
wait_for() {                      # a window whose title holds $1, within $2 seconds
  for _ in $(seq "$2"); do [ -n "$(windows "$1")" ] && return 0; sleep 1; done
  say "no window '$1' after $2 s"; return 1
}
focus() { for wid in $(windows "$1"); do xdotool windowfocus "$wid" 2>/dev/null || true; done; sleep 0.5; }
in_dialog() {                     # type a path into the file dialog titled $1 and accept it
  wait_for "$1" 20; focus "$1"; sleep 1
  xdotool key ctrl+a; xdotool type --delay 15 "$2"; sleep 0.5; xdotool key Return; sleep 2
}
launch() {                        # launch NAME [app arguments]: the app, its log in NAME's file
  local name=$1; shift
  HOME=$HOME_DIR MOFUSION_THREADS=${MOFUSION_THREADS:-1} "$VENV/bin/python" -m mofusion_gui.app "$@" \
    >"$OUT/app_$name.log" 2>&1 & APP=$!
  wait_for "MoFusion Studio" 60
  sleep 8
}
quit() { focus "MoFusion Studio"; xdotool key ctrl+q; wait "$APP" 2>/dev/null || true; APP=; }

# 1. a dance on the user's song, autosaved (every minute while there is unsaved work), then kill -9
say "screen ${W}x${H}; song $SONG"
launch first --audio "$SONG" --no-recovery
sleep "$SONG_WAIT"                # the song decodes
focus "MoFusion Studio"
xdotool key ctrl+Return
sleep "${GEN_WAIT:-60}"
for _ in $(seq 120); do ls "$AUTOSAVE"/*.mofusion >/dev/null 2>&1 && break; sleep 1; done
shot 01_dance_on_its_song
kill -9 "$APP"; wait "$APP" 2>/dev/null || true; APP=
say "left by the killed session: $(ls "$AUTOSAVE" | tr '\n' ' ')"

# 2. a launch without arguments: the demo song loads first; the restore offer names the work; Yes
launch restore
wait_for "Restore unsaved work" 60
focus "Restore unsaved work"
shot 02_restore_offer
xdotool key Return                # Yes
sleep "$SONG_WAIT"
focus "MoFusion Studio"
shot 03_restored_with_its_own_song
xdotool key ctrl+shift+s
in_dialog "Save project" "$OUT/walkthrough.mofusion"
quit
say "after Quit the autosave folder holds: $(ls "$AUTOSAVE" | tr '\n' ' ')"

# 3. the next launch offers nothing; open the project
launch open
sleep 5
shot 04_next_launch_offers_nothing
focus "MoFusion Studio"
xdotool key ctrl+shift+o
in_dialog "Open a project" "$OUT/walkthrough.mofusion"
sleep "$SONG_WAIT"
focus "MoFusion Studio"
shot 05_project_opened

# 4. File > Export > MP4 with music: 720p, no overlays
xdotool key alt+f; sleep 1                          # the File menu opens on its first item, Open song
for _ in 1 2 3 4 5 6 7 8; do xdotool key Down; done   # past Open checkpoint, project, Import, Live input,
                                                      # Open recent, Save, Save as
xdotool key Right; sleep 1                          # Export > opens on BVH
xdotool key Down Down Return                        # NPZ, MP4 with music
wait_for "Export MP4" 20
focus "Export MP4"
shot 06_export_dialog
xdotool key Return                                  # Choose file… (720p, no overlays: the defaults)
in_dialog "Export MP4" "$OUT/walkthrough_720p.mp4"
for _ in $(seq "${EXPORT_WAIT:-600}"); do [ -f "$OUT/walkthrough_720p.mp4" ] && break; sleep 1; done
sleep 3
shot 07_exported
say "ffprobe of walkthrough_720p.mp4: $(ffprobe -v error -select_streams v:0 -show_entries \
  stream=width,height,nb_frames -of csv=p=0 "$OUT/walkthrough_720p.mp4" 2>&1)"
quit
echo "wrote $OUT"
