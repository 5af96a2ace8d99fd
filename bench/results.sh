#!/usr/bin/env bash
# Measures what docs/results.md reports and writes it: every figure there comes from the outputs
# of the commands below (JSON, or the console a user sees), run on this checkout's build, and
# the page is stamped with the date, the commit and the machine. The README quotes only figures
# this page holds (tests/docs/manual.sh checks it).
#
# Usage: bash bench/results.sh [DIR...]   (after bash .ci/build; DIR: further folders of real
#        frames with <stem>.reference.json solves, evaluated beside assets/real-frames)
# Environment: STARCAL_RESULTS_QUICK=1 runs each evaluation small (a check of this script, not
#        figures to publish: the page then says so).
set -euo pipefail
cd "$(dirname "$0")/.."
top=$(pwd)
starcal=$top/build/starcal
[ -x "$starcal" ] || { echo "bench/results.sh: no build/starcal (run bash .ci/build first)" >&2; exit 2; }
quick=${STARCAL_RESULTS_QUICK:-0}
scale() { if [ "$quick" = 1 ]; then echo "$2"; else echo "$1"; fi; }  # full size, quick size

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The raw outputs stay in build/results-raw (this run's only), to be read or formatted again.
raw=build/results-raw
rm -rf "$raw"
mkdir -p "$raw"
step() { printf 'bench/results.sh: %s\n' "$*" >&2; }

# The worked example of the README, as a user runs it: four frames of one camera.
step "worked example"
mkdir -p "$work/cedar-frames"
cp assets/real-frames/cedar_{crappy,orion2,orion_trees,roof}.jpg "$work/cedar-frames/"
(cd "$work" && "$starcal" run --from-images cedar-frames/ --fov-deg 10.2 --out cedar-out --quiet) > "$raw/worked_example.txt"
(cd "$work" && "$starcal" run --from-images cedar-frames/ --out cedar-search --quiet) > "$raw/worked_example_search.txt" 2>&1

# The main job on its defaults, three times: the range of its whole-process time, and the same
# for a fixed control workload in the same sitting (the machine's state at the time).
step "main job timings"
timed() {  # timed FILE COMMAND...: the command's wall time in seconds, into FILE
  local file=$1 start
  shift
  start=$(date +%s.%N)
  "$@" > /dev/null
  awk -v start="$start" -v end="$(date +%s.%N)" 'BEGIN { printf "%.3f\n", end - start }' > "$file"
}
for k in 1 2 3; do
  timed "$raw/main_$k.time" "$starcal" run --frames "$(scale 100 10)" --out "$work/main-$k" --quiet
  timed "$raw/control_$k.time" "$starcal" eval-detect --random 20 --seed 1 --out "$work/control-$k.json"
done

step "eval-detect"
"$starcal" eval-detect --random "$(scale 200 20)" --seed 1 --out "$raw/eval_detect.json" > /dev/null
step "eval-identify"
"$starcal" eval-identify --random "$(scale 10000 50)" --seed 1 --out "$raw/eval_identify.json" > /dev/null
# Clutter: false spots as bright as the 4th brightest star, spots dropped, and both.
"$starcal" eval-identify --random "$(scale 10000 50)" --seed 33 --false-spots 5 --drop-fraction 0.2 \
  --out "$raw/eval_identify_false_and_dropped.json" > /dev/null
"$starcal" eval-identify --random "$(scale 10000 50)" --seed 33 --false-spots 10 --out "$raw/eval_identify_false.json" > /dev/null
"$starcal" eval-identify --random "$(scale 10000 50)" --seed 33 --drop-fraction 0.4 --out "$raw/eval_identify_dropped.json" > /dev/null
step "motion and clutter"
# Sequences tracked at three rates (about the camera's y axis), 100 ms exposures 100 ms apart.
for rate in 0.1 0.5 1; do
  "$starcal" eval-identify --random "$(scale 10000 100)" --seed 21 --rate-deg-s "0,$rate,0" --exposure-ms 100 --interval-ms 100 \
    --track --out "$raw/eval_track_$rate.json" > /dev/null
done
# Low signal: 3 ms exposures, short sequences over many skies, tracked and lost in space alike.
for mode in tracked lost; do
  track=""
  [ "$mode" = tracked ] && track="--track"
  "$starcal" eval-identify --random "$(scale 2000 100)" --seed 23 --rate-deg-s 0,0.5,0 --exposure-ms 3 --interval-ms 100 \
    --sequence-frames 10 $track --out "$raw/eval_low_signal_$mode.json" > /dev/null
done
# A detector in orbit: 500 hot pixels and 50 radiation hits a frame.
"$starcal" eval-identify --random "$(scale 10000 100)" --seed 25 --hot-pixels 500 --cosmic-rays 50 \
  --out "$raw/eval_identify_clutter.json" > /dev/null
"$starcal" eval-detect --random "$(scale 200 20)" --seed 1 --hot-pixels 500 --cosmic-rays 50 --out "$raw/eval_detect_clutter.json" > /dev/null
# Smeared stars at 1 deg/s in 100 ms: their centroids, and a calibration from 100 such frames.
"$starcal" eval-detect --random "$(scale 200 20)" --seed 1 --rate-deg-s 0,1,0 --exposure-ms 100 --out "$raw/eval_detect_smeared.json" > /dev/null
"$starcal" run --frames 100 --seed 27 --rate-deg-s 0,1,0 --exposure-ms 100 --save-frames none --quiet --out "$raw/smeared_run" > /dev/null
"$starcal" run --frames 100 --seed 27 --exposure-ms 100 --save-frames none --quiet --out "$raw/still_run" > /dev/null
step "experiment he2016"
"$starcal" experiment he2016 --seeds "$(scale 5 2)" --frames "$(scale 100 10)" --out "$raw/experiment" > /dev/null
step "experiment decentering"
"$starcal" experiment decentering --seeds "$(scale 5 2)" --frames "$(scale 100 10)" --out "$raw/experiment_decentering" > /dev/null
step "experiment ground"
"$starcal" experiment ground --seeds "$(scale 5 2)" --frames "$(scale 100 10)" --out "$raw/experiment_ground" > /dev/null
PYTHONPATH=build/python /usr/bin/python3 bench/observed_sky_vs_astropy.py "$raw/observed_sky_vs_astropy.json" 2> /dev/null || true
# Mirror images: every rendered frame flipped left-right, to be identified as one.
"$starcal" eval-identify --random "$(scale 1000 50)" --seed 7 --mirror --out "$raw/eval_identify_mirror.json" > /dev/null
# Fisheyes of 120 and 180 deg (all-sky cameras): identified from the data sheet's camera, and
# calibrated from 20 rendered frames each.
for field in 120 180; do
  "$starcal" eval-identify --sensor assets/sensors/fisheye$field.json --random "$(scale 1000 50)" --seed 9 \
    --out "$raw/eval_identify_fisheye$field.json" > /dev/null
  "$starcal" run --sensor assets/sensors/fisheye$field.json --frames 20 --seed 9 --save-frames none --quiet \
    --out "$raw/fisheye_run_$field" > /dev/null
done
step "eval-real"
# Named by position: the shipped frames first, then each further folder by its own name.
"$starcal" eval-real assets/real-frames --out "$raw/eval_real_1_shipped.json" > "$raw/eval_real_1_shipped.txt" 2>&1 || true
k=2
for dir in "$@"; do
  name=$(basename "$dir")
  "$starcal" eval-real "$dir" --out "$raw/eval_real_${k}_$name.json" > "$raw/eval_real_${k}_$name.txt" 2>&1 || true
  k=$((k + 1))
done
step "camera models of the real cameras"
# Each folder as a user runs it with no field known: each image size is a camera, searched,
# calibrated, and its model chosen by the data (OUT/<w>x<h>/calibration_joint_all.json).
"$starcal" run --from-images assets/real-frames --quiet --out "$raw/models_1_shipped" > "$raw/models_1_shipped.txt" 2>&1 || true
k=2
for dir in "$@"; do
  name=$(basename "$dir")
  "$starcal" run --from-images "$dir" --quiet --out "$raw/models_${k}_$name" > "$raw/models_${k}_$name.txt" 2>&1 || true
  k=$((k + 1))
done

step "no field given"
# Every shared database level of 1-60 deg, built (not read from the cache) and sized.
build/bench/database_sizes 1:60 > "$raw/database_sizes.txt"
# Real frames solved with no field in one Python process, beside the same frames with the field
# known to 5 % (the further folders when given: the shipped frames are some of theirs).
blind_dirs=("$@")
[ ${#blind_dirs[@]} -eq 0 ] && blind_dirs=(assets/real-frames)
PYTHONPATH=build/python /usr/bin/python3 bench/blind_search.py "${blind_dirs[@]}" > "$raw/blind_search.txt" 2>&1 || true
# Rendered frames identified with no camera given, for four fields.
for sensor in he2016 wide40 narrow4 narrow1.4; do
  "$starcal" eval-identify --sensor "assets/sensors/$sensor.json" --random "$(scale 10000 50)" --seed 35 --fov-deg 1:60 \
    --out "$raw/eval_blind_$sensor.json" > /dev/null
done
# run --from-images with no camera option, whole process, the cache built: seconds and frames.
k=1
for dir in "${blind_dirs[@]}"; do
  timed "$raw/blind_run_$k.time" "$starcal" run --from-images "$dir" --quiet --out "$work/blind-run-$k"
  find "$dir" -maxdepth 1 \( -name '*.png' -o -name '*.jpg' \) | wc -l > "$raw/blind_run_$k.frames"
  k=$((k + 1))
done

step "benchmarks"
for bench in bench_detect bench_identify_calibrate; do
  [ -x "build/bench/$bench" ] || continue
  "build/bench/$bench" --benchmark_format=json --benchmark_repetitions="$(scale 5 1)" --benchmark_min_time=0.05 \
    > "$raw/$bench.json" 2> /dev/null || true
done

# The README's set-up commands, when bench/setup_times.sh has timed them (a fresh clone and a
# whole build: too long to repeat here every time).
setup=${STARCAL_SETUP_TIMES:-build/setup_times.json}
[ -f "$setup" ] && cp "$setup" "$raw/setup_times.json"

step "writing docs/results.md"
python3 bench/write_results.py "$raw" "$quick" > "$work/results.md"
mv "$work/results.md" docs/results.md
step "done: docs/results.md"
