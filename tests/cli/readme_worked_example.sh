#!/usr/bin/env bash
# The README's worked example for a real camera, run verbatim: its sensor file and its commands
# (FRAMES/ becomes a folder of the three PiFinder frames of ../shared/real-frames, ./build/starcal
# the binary under test). Skips (77) when the real frames are absent.
set -euo pipefail
starcal=$1
readme=$2
frames_dir=${STARCAL_REAL_FRAMES:-$(dirname "$readme")/../shared/real-frames}
if [ ! -f "$frames_dir/pifinder_orion_bad.png" ]; then
  echo "SKIP: no real frames at $frames_dir (set STARCAL_REAL_FRAMES to run)"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir "$work/FRAMES"
cp "$frames_dir"/pifinder_{orion_bad,pifinder_debug,pifinder_debug_01}.png "$work/FRAMES/"
# The section's first JSON block is the sensor file; its first sh block holds the commands.
section=$(sed -n '/^## Real cameras/,/^## /p' "$readme")
sensor_name=$(printf '%s\n' "$section" | grep -o -- '--sensor [^ ]*\.json' | head -1 | cut -d' ' -f2)
printf '%s\n' "$section" | awk '/^```json/{f=1;next} /^```/{if(f){exit}} f' > "$work/$sensor_name"
commands=$(printf '%s\n' "$section" | awk '/^```sh/{f=1;next} /^```/{if(f){exit}} f')
[ -s "$work/$sensor_name" ] && [ -n "$commands" ] || { echo "FAIL: no worked example found in $readme"; exit 1; }
cd "$work"
status=0
while IFS= read -r line; do
  [ -z "$line" ] && continue
  command=${line%%#*}
  out=$(printf '%s' "$command" | grep -o -- '--out [^ ]*' | cut -d' ' -f2)
  echo "README: $command"
  eval "${command/.\/build\/starcal/\"$starcal\"}" > "$work/log.txt" 2>&1 || { cat "$work/log.txt"; echo "FAIL: exit $?"; status=1; continue; }
  identified=$(grep -o '"frames_identified": [0-9]*' "$out/summary.json" | grep -o '[0-9]*$')
  [ "$identified" -eq 3 ] || { echo "FAIL: $identified of 3 frames identified"; status=1; }
  ls "$out"/*.wcs > /dev/null || { echo "FAIL: no .wcs written"; status=1; }
done <<< "$commands"
[ $status -eq 0 ] && echo "PASS: the README's worked example identifies all three frames, each command"
exit $status
