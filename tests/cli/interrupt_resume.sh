#!/usr/bin/env bash
# An interrupted `starcal run` leaves no partial files, and `--resume` then produces JSON outputs
# identical byte for byte to an uninterrupted run (timings.json, the one file of times, aside).
set -euo pipefail
starcal=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$starcal" run --frames 60 --seed 7 --quiet --out "$work/whole"
"$starcal" run --frames 60 --seed 7 --quiet --out "$work/parts" &
pid=$!
# Interrupt mid-run: once the first frame is complete (the handler is installed before any frame
# starts), whatever the machine's speed or a sanitizer's start-up time.
for _ in $(seq 1 600); do
  [ -n "$(find "$work/parts" -name '*.id.json' 2>/dev/null | head -1)" ] && break
  sleep 0.1
done
# SIGTERM: a non-interactive shell starts background jobs with SIGINT ignored.
kill -TERM "$pid"
set +e
wait "$pid"
code=$?
set -e
echo "interrupted run exited with $code"
[ "$code" -eq 130 ] || { echo "FAIL: expected exit code 130 after SIGTERM"; exit 1; }
leftovers=$(find "$work/parts" -name '.*tmp-*' | wc -l)
[ "$leftovers" -eq 0 ] || { echo "FAIL: $leftovers temporary files left behind"; exit 1; }
[ ! -e "$work/parts/summary.json" ] || { echo "FAIL: summary.json written by an interrupted run"; exit 1; }
done_before=$(find "$work/parts" -name "*.id.json" | wc -l)
echo "frames complete before --resume: $done_before of 60"
"$starcal" run --frames 60 --seed 7 --quiet --resume --out "$work/parts"
status=0
for file in "$work/whole"/*.json "$work/whole"/frames.csv "$work/whole"/*.png; do
  name=$(basename "$file")
  [ "$name" = timings.json ] && continue
  cmp -s "$file" "$work/parts/$name" || { echo "FAIL: $name differs after resume"; status=1; }
done
[ "$(ls "$work/whole" | wc -l)" -eq "$(ls "$work/parts" | wc -l)" ] || { echo "FAIL: different file sets"; status=1; }
[ $status -eq 0 ] && echo "PASS: resumed run identical to the uninterrupted one"
exit $status
