#!/usr/bin/env bash
# The README's worked example for a real camera, run verbatim: its sensor file and its commands,
# on the frames shipped in assets/real-frames (./build/starcal becomes the binary under test,
# assets/ the checkout's). Every `run` in it must identify every frame and write a .wcs.
set -euo pipefail
starcal=$1
readme=$2
checkout=$(cd "$(dirname "$readme")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The section's first JSON block is the sensor file; its first sh block holds the commands.
section=$(sed -n '/^## Real cameras/,/^## /p' "$readme")
sensor_name=$(printf '%s\n' "$section" | grep -o -- '--sensor [^ ]*\.json' | head -1 | cut -d' ' -f2)
printf '%s\n' "$section" | awk '/^```json/{if(!done)f=1;next} /^```/{if(f){f=0;done=1}} f' > "$work/$sensor_name"
commands=$(printf '%s\n' "$section" | awk '/^```sh/{if(!done)f=1;next} /^```/{if(f){f=0;done=1}} f')
[ -s "$work/$sensor_name" ] && [ -n "$commands" ] || { echo "FAIL: no worked example found in $readme"; exit 1; }
cd "$work"
status=0
while IFS= read -r line; do
  [ -z "$line" ] && continue
  command=${line%%#*}
  command=${command//assets\//$checkout/assets/}
  command=${command/.\/build\/starcal/\"$starcal\"}
  echo "README: $line"
  eval "$command" > "$work/log.txt" 2>&1 || { cat "$work/log.txt"; echo "FAIL: exit $?"; status=1; continue; }
  case "$command" in *" run "*) ;; *) continue ;; esac
  out=$(printf '%s' "$command" | grep -o -- '--out [^ ]*' | cut -d' ' -f2)
  frames=$(grep -o '"frames": [0-9]*' "$out/summary.json" | head -1 | grep -o '[0-9]*$')
  identified=$(grep -o '"frames_identified": [0-9]*' "$out/summary.json" | grep -o '[0-9]*$')
  [ "$frames" -gt 0 ] && [ "$identified" -eq "$frames" ] || { echo "FAIL: $identified of $frames frames identified"; status=1; }
  ls "$out"/*.wcs > /dev/null || { echo "FAIL: no .wcs written"; status=1; }
  grep -q 'quality: ' "$work/log.txt" || { echo "FAIL: no quality line printed"; status=1; }
done <<< "$commands"
[ $status -eq 0 ] && echo "PASS: the README's worked example identifies every frame, each run"
exit $status
