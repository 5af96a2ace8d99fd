#!/usr/bin/env bash
# The README's GNU parallel recipe ("Campaigns across machines"), taken from the README's text,
# scaled down and run: the merged folder must hold summary.json and every calibration byte for
# byte as one `starcal run` of the same frames. Then the same campaign interrupted (parallel and
# its shards killed, as by Ctrl-C or a lost machine): its merge must refuse and name an unfinished
# shard, and the README's "same parallel line with run --resume" must finish it to the same bytes.
# Skips (exit 77) only when GNU parallel is not installed.
# Usage: parallel_recipe.sh <starcal binary> <README.md>
set -euo pipefail
starcal=$(realpath "$1")
readme=$2

skip() { echo "SKIP: $*"; exit 77; }
status=0
fail() { echo "FAIL: $*"; status=1; }
die() { echo "FAIL: $*"; exit 1; }

command -v parallel > /dev/null || skip "GNU parallel not found (Debian parallel, installed by .ci/install-deps)"

work=$(mktemp -d)
interrupted_pid=""
# shellcheck source=bench/lost_machine.sh
source "$(dirname "$0")/../../bench/lost_machine.sh"
cleanup() {
  [ -z "$interrupted_pid" ] || kill_all_started_by "$interrupted_pid"
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
# GNU parallel keeps its files in ~/.parallel; a test leaves the user's home alone.
export PARALLEL_HOME=$work/parallel-home

# --- The campaign's size, from the binary's speed ---------------------------------------------------
# The interruption below must come while shards run; a sanitizer build is ~20 times slower than
# the plain one, so the frames per shard come from timing 20 (start-up included, an
# underestimate): ~2 s worth, 10 to 100 frames (100 for the plain build here, 10 for the ASan one).
t0=$(date +%s%N)
"$starcal" run --frames 20 --seed 1 --save-frames none --quiet --out "$work/probe" > "$work/probe.txt" 2>&1 ||
  { cat "$work/probe.txt"; die "starcal run fails (its output above)"; }
t1=$(date +%s%N)
shard_frames=$((2 * 20 * 1000000000 / (t1 - t0 + 1)))
shard_frames=$((shard_frames < 10 ? 10 : shard_frames > 100 ? 100 : shard_frames))
frames=$((4 * shard_frames))
echo "campaign of $frames frames in 4 shards (20 frames took $(((t1 - t0) / 1000000)) ms)"

# --- The recipe, from the README's text: the section's first sh block ------------------------------
recipe=$(sed -n '/^## Campaigns across machines/,/^## /p' "$readme" | awk '/^```sh/{if(!done)f=1;next} /^```/{if(f){f=0;done=1}} f')
run_line=$(printf '%s\n' "$recipe" | grep '^parallel ') || die "no 'parallel ...' line in the first sh block of $readme's campaign section"
merge_line=$(printf '%s\n' "$recipe" | grep ' merge ') || die "no merge line in the first sh block of $readme's campaign section"
# Scaled down, changing only this: 100000 frames -> $frames (sized above); 16 shards -> 4
# (the whole word 16: --shard {}/16 and seq 16); ./build/starcal -> the binary under test (the
# lines run in a scratch folder, not the checkout).
scale() { sed -e "s/--frames 100000/--frames $frames/" -e 's/\b16\b/4/g' -e "s#\./build/starcal#$starcal#g"; }
run_line=$(printf '%s\n' "$run_line" | scale)
merge_line=$(printf '%s\n' "$merge_line" | scale)

compare() {  # merged folder against one run
  local merged=$1 file name
  for file in "$work"/whole/summary.json "$work"/whole/frames.csv "$work"/whole/calibration_*.json "$work"/whole/calibration_*.yaml; do
    name=$(basename "$file")
    cmp -s "$file" "$merged/$name" || fail "$merged/$name differs from one run's (or is missing)"
  done
  [ "$(cd "$merged" 2> /dev/null && ls calibration_* | tr '\n' ' ')" = "$(cd "$work/whole" && ls calibration_* | tr '\n' ' ')" ] ||
    fail "$merged holds other calibration files than one run"
}

# --- One run of the same frames: the reference (the recipe's command without shard and folder) ---
reference=$(printf '%s\n' "$run_line" | sed -e 's/^parallel //' -e 's/ :::.*//' -e 's/--shard [^ ]*//' -e 's/--out [^ ]*//')
(cd "$work" && eval "$reference --out whole") > "$work/log.txt" 2>&1 || { cat "$work/log.txt"; die "the reference run failed: $reference"; }

# --- The recipe as written -----------------------------------------------------------------------------
mkdir "$work/clean"
for line in "$run_line" "$merge_line"; do
  echo "README: $line"
  (cd "$work/clean" && eval "$line") > "$work/log.txt" 2>&1 || { code=$?; cat "$work/log.txt"; die "exit $code from: $line"; }
done
compare "$work/clean/campaign"

# --- Interrupted, refused, resumed ----------------------------------------------------------------------
mkdir "$work/interrupted"
# Under its own setsid, so that parallel and every shard it started can be killed together.
(cd "$work/interrupted" && exec setsid bash -c "$run_line" > /dev/null 2>&1) &
interrupted_pid=$!
for _ in $(seq 600); do
  [ -n "$(find "$work/interrupted" -name '*.id.json' 2> /dev/null | head -1)" ] && break
  sleep 0.05
done
kill -TERM -- "-$interrupted_pid" 2> /dev/null || true
wait "$interrupted_pid" || true
# Every shard of it gone before its folders are looked at: wait covers only the setsid leader,
# and parallel runs each shard in a process group of its own.
for _ in $(seq 100); do [ -n "$(processes_started_by "$interrupted_pid")" ] || break; sleep 0.1; done
[ -z "$(processes_started_by "$interrupted_pid")" ] || die "the interrupted campaign's processes outlived SIGTERM by 10 s"
interrupted_pid=""
unfinished=()
for k in 1 2 3 4; do [ -e "$work/interrupted/shard-$k/summary.json" ] || unfinished+=("$k"); done
echo "interrupted with shards ${unfinished[*]:-(none)} of 4 unfinished"
[ ${#unfinished[@]} -gt 0 ] || die "every shard had finished before the interruption: raise \$frames"
set +e
said=$(cd "$work/interrupted" && eval "$merge_line" 2>&1)
code=$?
set -e
# The shard it names: "shard K/4 is missing|not complete", or "shard-K: not started or killed
# while starting" (killed before its run.json). "|| true": a message naming none is reported below.
named=$(printf '%s\n' "$said" | grep -o 'shard [0-9]*/4 is \(missing\|not complete\)\|shard-[0-9]*: not started' |
  sed -n 1p | sed 's#^shard[ -]\([0-9]*\).*#\1#' || true)
[ "$code" -ne 0 ] && [[ " ${unfinished[*]} " == *" ${named:-x} "* ]] ||
  fail "the merge of the interrupted campaign exited $code and named no unfinished shard (${unfinished[*]}); it said: $said"
echo "merge of the interrupted campaign (exit $code): $said"
[ ! -e "$work/interrupted/campaign" ] || fail "a refused merge left a campaign folder behind"
# The README: "An interrupted campaign is finished by the same parallel line with run --resume".
resume_line=${run_line/ run / run --resume }
for line in "$resume_line" "$merge_line"; do
  echo "README, resumed: $line"
  (cd "$work/interrupted" && eval "$line") > "$work/log.txt" 2>&1 || { code=$?; cat "$work/log.txt"; fail "exit $code from: $line"; }
done
compare "$work/interrupted/campaign"

[ $status -eq 0 ] && echo "PASS: the README's GNU parallel recipe ($frames frames, 4 shards) merges to one run's bytes, also interrupted and resumed"
exit $status
