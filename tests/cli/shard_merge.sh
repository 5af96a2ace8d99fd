#!/usr/bin/env bash
# A campaign split across machines gives the numbers of one run: 4 shards (`run --shard K/N`)
# merged with `starcal merge` write summary.json, frames.csv and every calibration byte for byte
# as one run of the same frames. `merge --combine`, which combines the shards' fits without
# reading their frames, gives the same counts, medians and frame table exactly and calibrations
# within a small fraction of their standard errors. Merging refuses a missing or repeated shard,
# a shard of another run, and (--combine) a shard without its frame table.
set -euo pipefail
starcal=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$starcal" run --frames 14 --seed 21 --quiet --out whole > /dev/null
for k in 1 2 3 4; do "$starcal" run --frames 14 --seed 21 --shard "$k/4" --quiet --out "shard$k" > /dev/null; done
"$starcal" merge shard1 shard2 shard3 shard4 --out merged > /dev/null
status=0
expect_refusal() {  # what it should say, then the command
  local fragment=$1
  shift
  set +e
  output=$("$@" 2>&1)
  code=$?
  set -e
  if [ "$code" -ne 3 ] || [[ "$output" != *"$fragment"* ]]; then
    echo "FAIL: '$*' exited $code saying: $output (expected 3 and '$fragment')"
    status=1
  fi
}
for file in whole/summary.json whole/frames.csv whole/calibration_*.json whole/calibration_*.yaml; do
  name=$(basename "$file")
  cmp -s "$file" "merged/$name" || { echo "FAIL: merged/$name differs from one run's"; status=1; }
done
"$starcal" merge shard1 shard2 shard3 shard4 --combine --out combined > /dev/null
cmp -s whole/frames.csv combined/frames.csv || { echo "FAIL: merge --combine wrote another frames.csv"; status=1; }
/usr/bin/python3 - whole/summary.json combined/summary.json <<'PY' || status=1
import json, sys
whole, combined = (json.load(open(path)) for path in sys.argv[1:3])
failures = []
for key in ("frames", "frames_identified", "failures", "not_identified", "identification"):
    if whole[key] != combined[key]:
        failures.append(f"{key} differs")
for key in ("truth_stars_on_detector", "detected", "false_detections", "completeness_by_magnitude"):
    if whole["detection"][key] != combined["detection"][key]:
        failures.append(f"detection.{key} differs")
rms = (whole["detection"]["centroid_snr_ge_20"]["rms_per_axis_px"], combined["detection"]["centroid_snr_ge_20"]["rms_per_axis_px"])
if abs(rms[0] - rms[1]) > 1e-12 * rms[0]:
    failures.append(f"centroid rms {rms[0]} against {rms[1]}")
if combined.get("calibrations_combined_from_shards") != 4:
    failures.append("calibrations_combined_from_shards is not 4")
joint_whole, joint_combined = whole["calibrations"][0], combined["calibrations"][0]
for name, parameter in joint_whole["parameters"].items():
    off = abs(joint_combined["parameters"][name]["value"] - parameter["value"]) / parameter["standard_error"]
    ratio = joint_combined["parameters"][name]["standard_error"] / parameter["standard_error"]
    if off > 0.05 or not 0.8 < ratio < 1.25:
        failures.append(f"joint {name}: {off:.3f} standard errors off, standard error x{ratio:.3f}")
if "combined from 4 fits" not in joint_combined["note"]:
    failures.append("the joint calibration's note does not say it was combined")
for failure in failures:
    print("FAIL: merge --combine:", failure)
sys.exit(1 if failures else 0)
PY
mv shard3/frames.csv shard3-frames.csv
expect_refusal "shard3: no frames.csv" "$starcal" merge shard1 shard2 shard3 shard4 --combine --out m7
mv shard3-frames.csv shard3/frames.csv
[ "$(ls shard1/*.id.json | wc -l)" -eq 3 ] || { echo "FAIL: shard 1/4 of 14 frames should hold frames 0-2"; status=1; }
expect_refusal "shard 4/4 is missing" "$starcal" merge shard1 shard2 shard3 --out m2
# Every shard a campaign lacks is named at once: one unfinished (no summary.json) and one missing.
mv shard2/summary.json shard2-summary.json
expect_refusal "shard 2/4 is not complete (shard2: no summary.json; finish it with --resume); shard 4/4 is missing" \
  "$starcal" merge shard1 shard2 shard3 --out m6
mv shard2-summary.json shard2/summary.json
expect_refusal "is also in" "$starcal" merge shard1 shard2 shard3 shard3 --out m3
"$starcal" run --frames 14 --seed 22 --shard 4/4 --quiet --out other4 > /dev/null
expect_refusal "not a shard of the same run" "$starcal" merge shard1 shard2 shard3 other4 --out m4
expect_refusal "not a shard" "$starcal" merge whole shard2 --out m5
[ $status -eq 0 ] && echo "PASS: 4 shards merged equal one run; bad merges refused"
exit $status
