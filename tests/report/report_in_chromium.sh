#!/usr/bin/env bash
# Renders report.html of a small `starcal run` in headless Chromium: the page must load from
# disk with no network, show all its plots and the frame view; a screenshot is kept as an
# artefact in build/test-artifacts/. Skips (exit 77) only when Chromium is not installed.
set -euo pipefail
starcal=$1
artifacts=$2
browser=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$browser" ]; then
  echo "SKIPPED: chromium is not installed (bash .ci/install-deps installs it)"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$artifacts"
"$starcal" run --frames 12 --seed 3 --quiet --out "$work/out"
flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking
       --disable-component-update --disable-sync --user-data-dir="$work/profile")
timeout 120 "$browser" "${flags[@]}" --dump-dom "file://$work/out/report.html" > "$work/dom.html" 2>/dev/null
timeout 120 "$browser" "${flags[@]}" --window-size=1250,4800 --screenshot="$artifacts/report.png" \
  "file://$work/out/report.html" >/dev/null 2>&1
plots=$(grep -o '<svg xmlns' "$work/dom.html" | wc -l)
images=$(grep -o 'src="data:image/png;base64,' "$work/dom.html" | wc -l)
size=$(stat -c %s "$artifacts/report.png")
echo "report DOM: $plots plots, $images embedded images; screenshot $size bytes"
[ "$plots" -ge 7 ] || { echo "FAIL: expected at least 7 plots in the rendered report"; exit 1; }
[ "$images" -ge 1 ] || { echo "FAIL: the frame view is missing"; exit 1; }
grep -q 'Table 2' "$work/dom.html" || { echo "FAIL: no Table 2 section"; exit 1; }
# A blank page screenshots to a few kB; plots, tables and the frame make it far larger.
[ "$size" -gt 100000 ] || { echo "FAIL: screenshot is nearly empty"; exit 1; }

# A real-camera run (the shipped frames of one camera): the report shows where each frame looks,
# as its .id.json says, its pixel scale, and the calibration's verdict; a screenshot is kept too.
assets=$(cd "$(dirname "$0")/../../assets" && pwd)
mkdir "$work/photos"
cp "$assets"/real-frames/cedar_{crappy,orion2,orion_trees,roof}.jpg "$work/photos/"
"$starcal" run --from-images "$work/photos" --fov-deg 10.2 --quiet --out "$work/real" > "$work/real.txt"
timeout 120 "$browser" "${flags[@]}" --dump-dom "file://$work/real/report.html" > "$work/real-dom.html" 2>/dev/null
timeout 120 "$browser" "${flags[@]}" --window-size=1250,3600 --screenshot="$artifacts/report-real-camera.png" \
  "file://$work/real/report.html" >/dev/null 2>&1
for id in "$work"/real/*.id.json; do
  ra=$(grep -o '"centre_ra_deg": [-0-9.e]*' "$id" | grep -o '[-0-9.e]*$')
  scale=$(grep -o '"pixel_scale_arcsec": [-0-9.e]*' "$id" | grep -o '[-0-9.e]*$')
  ra_text=$(printf '%.4f' "$ra")
  scale_text=$(printf '%.3f' "$scale")
  grep -q "$ra_text" "$work/real-dom.html" || { echo "FAIL: the report lacks $(basename "$id")'s centre RA $ra_text"; exit 1; }
  grep -q "$scale_text" "$work/real-dom.html" || { echo "FAIL: the report lacks $(basename "$id")'s pixel scale $scale_text"; exit 1; }
  grep -q "centre RA $ra_text" "$work/real.txt" || { echo "FAIL: the console lacks $(basename "$id")'s centre RA $ra_text"; exit 1; }
done
grep -q 'Quality: \(good\|weak\)' "$work/real-dom.html" || { echo "FAIL: no calibration verdict in the real-camera report"; exit 1; }
grep -q 'true vs estimated' "$work/real-dom.html" && { echo "FAIL: a plot speaks of a truth a photograph does not have"; exit 1; }
views=$(grep -o 'type="checkbox" id="view' "$work/real-dom.html" | wc -l)
[ "$views" -eq 4 ] || { echo "FAIL: $views frame views in the real-camera report, 4 expected"; exit 1; }
# The first screen (1250 x 800) holds where each frame points and the recommended calibration:
# a copy of the report measures where the two end, as the browser lays them out.
first_screen=800
sed 's|</body>|<script>const end = s => Math.round(document.querySelector(s).getBoundingClientRect().bottom); document.body.insertAdjacentHTML("beforeend", `<pre id="layout">frames ${end("table.pointings")} calibration ${end("table.recommended")}</pre>`);</script></body>|' \
  "$work/real/report.html" > "$work/real/report-measured.html"
timeout 120 "$browser" "${flags[@]}" --window-size=1250,$first_screen --dump-dom "file://$work/real/report-measured.html" > "$work/measured.html" 2>/dev/null
timeout 120 "$browser" "${flags[@]}" --window-size=1250,$first_screen --screenshot="$artifacts/report-real-camera-first-screen.png" \
  "file://$work/real/report.html" >/dev/null 2>&1
layout=$(grep -o 'frames [0-9]* calibration [0-9]*' "$work/measured.html") || { echo "FAIL: the report's layout could not be measured"; exit 1; }
read -r _ frames_end _ calibration_end <<< "$layout"
echo "real-camera report, first screen of $first_screen px: the pointing table ends at $frames_end px, the calibration at $calibration_end px"
[ "$frames_end" -le "$first_screen" ] && [ "$calibration_end" -le "$first_screen" ] ||
  { echo "FAIL: the pointing table and the recommended calibration are not both in the first screen"; exit 1; }
echo "real-camera report: 4 frames with their centres, pixel scales and views, and the calibration verdict"
echo "PASS"
