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
echo "PASS"
