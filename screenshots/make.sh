#!/usr/bin/env bash
# Screenshots of the running workbench under Xvfb, for the README.
#   apt-get install -y xvfb imagemagick libgl1-mesa-dri xdotool   (once; xdotool for the tracking shot)
#   bash screenshots/make.sh            (from the repository root; builds the release binary)
# Each shot starts the real app on the bundled demo, waits for the worker, grabs the X screen.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
BIN="${CARGO_TARGET_DIR:-target}/release/cairn"
DISPLAY_NUM=:97
Xvfb "$DISPLAY_NUM" -screen 0 1600x1000x24 >/dev/null 2>&1 &
XVFB=$!
trap 'kill $XVFB 2>/dev/null || true' EXIT
sleep 1
# A throwaway config folder so the shots do not depend on (or change) the user's remembered state.
export XDG_DATA_HOME="$(mktemp -d)" XDG_CONFIG_HOME="$(mktemp -d)"

shot() { # name, wait seconds, cairn gui arguments...
  local name=$1 wait=$2
  shift 2
  DISPLAY=$DISPLAY_NUM "$BIN" gui "$@" >/dev/null 2>&1 &
  local app=$!
  sleep "$wait"
  DISPLAY=$DISPLAY_NUM import -window root "screenshots/$name.png"
  kill $app 2>/dev/null || true
  wait $app 2>/dev/null || true
  echo "screenshots/$name.png"
}

# Steps through the sequence with the arrow key, so tracking runs frame by frame.
tracks_shot() {
  DISPLAY=$DISPLAY_NUM "$BIN" gui "$SEQ" --preset presets/faster_hazcam.ron --frame 0 --view hazards >/dev/null 2>&1 &
  local app=$!
  sleep 6
  local win
  win=$(DISPLAY=$DISPLAY_NUM xdotool search --name cairn | head -1)
  DISPLAY=$DISPLAY_NUM xdotool windowfocus "$win" mousemove 700 500
  for _ in $(seq 1 9); do
    DISPLAY=$DISPLAY_NUM xdotool key Right
    sleep 1
  done
  sleep 2
  DISPLAY=$DISPLAY_NUM import -window root screenshots/workbench_tracks.png
  kill $app 2>/dev/null || true
  wait $app 2>/dev/null || true
  echo screenshots/workbench_tracks.png
}

SEQ=assets/demo/sequence
MASTCAM=assets/demo/marsdata/images
shot workbench_hazards 8 "$SEQ" --preset presets/faster_hazcam.ron --frame 6 --view hazards
shot workbench_instances 8 "$SEQ" --preset presets/faster_hazcam.ron --frame 6 --view instances
shot workbench_height 8 "$SEQ" --preset presets/faster_hazcam.ron --frame 3 --view height
shot workbench_itti_grid 10 "$SEQ" --preset presets/itti.ron --frame 6 --view feature-grid
shot workbench_binary_histogram 8 "$MASTCAM" --preset presets/rudinac.ron --view binary
shot workbench_compare 10 "$MASTCAM" --preset presets/mars_mastcam.ron --compare presets/rudinac.ron --view compare
# No --preset: the built-in default (presets/default.ron) on one Mastcam sample.
shot workbench_default 15 "$MASTCAM/1401_1401ML0068650120601763E01_DXXX.jpg" --view hazards
convert screenshots/workbench_default.png -quality 85 screenshots/workbench_default.jpg && rm screenshots/workbench_default.png
if command -v xdotool >/dev/null; then tracks_shot; else echo "xdotool missing: no tracking shot"; fi
