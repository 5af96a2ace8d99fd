#!/usr/bin/env bash
# Interrupted campaigns, recovered as the README says. N times: the README's GNU parallel line
# ("Campaigns across machines", taken from its text and scaled down) is killed at a random moment
# of its run (SIGKILL to every process it started, as a lost machine; or SIGTERM to it, as a
# scheduler's cancel), sometimes with every fsync slowed so that kills land between a file's
# writing and its rename; then the README's recovery, "the same parallel line with run --resume",
# and its merge line are run as written. The merged folder must hold one uninterrupted run's
# bytes, and every shard folder an uninterrupted shard's, except the files that hold times
# (timings.json, and report.html, which shows them) and the writer's bookkeeping (.starcal-lock:
# its PID; .starcal-manifest: the names it wrote, compared as a set). Prints "recovered K / N"
# and, for each campaign that was not, what it saw; exits 1 unless all were recovered.
#
# Usage: bench/interrupted_campaigns.sh N [STARCAL [README]]   (default build/starcal, README.md)
# Environment: STARCAL_CAMPAIGN_SEED   the random kills' seed (default: from the clock; printed)
#              STARCAL_FSYNC_DELAY_US  how long a slowed fsync waits (default 300000); 0: never slowed
#              STARCAL_CAMPAIGN_KEEP_FAILED  a folder to copy each campaign that was not recovered into
# Slowing fsync needs strace (.ci/install-deps installs it) and ptrace; without them every
# campaign runs at speed. Exits 77 (a skip) without GNU parallel, 2 when a reference run fails.
set -euo pipefail
campaigns=${1:?usage: bench/interrupted_campaigns.sh N [STARCAL [README]]}
repo=$(cd "$(dirname "$0")/.." && pwd)
starcal=$(realpath "${2:-$repo/build/starcal}")
readme=${3:-$repo/README.md}
seed=${STARCAL_CAMPAIGN_SEED:-$(date +%s)}
fsync_delay_us=${STARCAL_FSYNC_DELAY_US:-300000}
keep_failed=${STARCAL_CAMPAIGN_KEEP_FAILED:-}
shards=4
frames=32  # 8 a shard: each shard runs long enough to be killed in the middle, short enough for N of them
RANDOM=$seed

die() { echo "bench/interrupted_campaigns.sh: $*" >&2; exit 2; }
[ -x "$starcal" ] || die "no starcal binary at $starcal (build it first)"
# Exit 77 (a skip, to ctest) without GNU parallel: the README's line cannot run.
command -v parallel > /dev/null || { echo "SKIP: GNU parallel not found (Debian parallel, installed by .ci/install-deps)"; exit 77; }
# fsync, fdatasync and syncfs held at their entry; --seccomp-bpf stops the processes at these calls only.
# LeakSanitizer cannot run under ptrace and fails the process at its exit: a sanitizer build
# checks leaks in every other test, not in the traced ones.
slowed="env ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0 strace -f --seccomp-bpf -qq -o /dev/null -e trace=fsync,fdatasync,syncfs -e inject=fsync,fdatasync,syncfs:delay_enter=$fsync_delay_us"
slowing=0
# A container may forbid ptrace: then every campaign runs at speed, and the tally says so.
if [ "$fsync_delay_us" -gt 0 ] && command -v strace > /dev/null && $slowed true 2> /dev/null; then slowing=1; fi

work=$(mktemp -d)
running=""  # the setsid leader of the campaign being interrupted
# shellcheck source=bench/lost_machine.sh
source "$repo/bench/lost_machine.sh"
cleanup() {
  [ -z "$running" ] || kill_all_started_by "$running"
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
# GNU parallel keeps its files in ~/.parallel; this leaves the user's home alone.
export PARALLEL_HOME=$work/parallel-home

# --- The recipe, from the README's text: the campaign section's first sh block -------------------
recipe=$(sed -n '/^## Campaigns across machines/,/^## /p' "$readme" | awk '/^```sh/{if(!done)f=1;next} /^```/{if(f){f=0;done=1}} f')
run_line=$(printf '%s\n' "$recipe" | grep '^parallel ') || die "no 'parallel ...' line in the first sh block of $readme's campaign section"
merge_line=$(printf '%s\n' "$recipe" | grep ' merge ') || die "no merge line in the first sh block of $readme's campaign section"
# Scaled down, changing only this: 100000 frames -> $frames; 16 shards -> $shards (the whole word
# 16: --shard {}/16 and seq 16); ./build/starcal -> the binary measured (the lines run in scratch folders).
scale() { sed -e "s/--frames 100000/--frames $frames/" -e "s/\b16\b/$shards/g" -e "s#\./build/starcal#$starcal#g"; }
run_line=$(printf '%s\n' "$run_line" | scale)
merge_line=$(printf '%s\n' "$merge_line" | scale)
# The README: "An interrupted campaign is finished by the same parallel line with run --resume".
resume_line=${run_line/ run / run --resume }
[ "$resume_line" != "$run_line" ] || die "the parallel line holds no ' run ': $run_line"
milliseconds() { echo $(($(date +%s%N) / 1000000)); }
in_folder() {  # in_folder DIR LOG LINE: the line run in DIR, its output in LOG; its exit code
  local code=0
  (cd "$1" && eval "$3") > "$2" 2>&1 || code=$?
  return $code
}

# --- References: one run of the frames, and the recipe run through uninterrupted -------------------
reference=$(printf '%s\n' "$run_line" | sed -e 's/^parallel //' -e 's/ :::.*//' -e 's/--shard [^ ]*//' -e 's/--out [^ ]*//')
mkdir -p "$work/reference/clean"
in_folder "$work/reference" "$work/reference/whole.log" "$reference --out whole" ||
  { cat "$work/reference/whole.log"; die "the reference run failed: $reference"; }
start=$(milliseconds)
in_folder "$work/reference/clean" "$work/reference/clean.log" "$run_line" || { cat "$work/reference/clean.log"; die "the recipe failed: $run_line"; }
campaign_ms=$(($(milliseconds) - start))
in_folder "$work/reference/clean" "$work/reference/merge.log" "$merge_line" || { cat "$work/reference/merge.log"; die "the merge failed: $merge_line"; }
slowed_ms=$campaign_ms
if [ $slowing = 1 ]; then
  mkdir -p "$work/reference/slowed"
  start=$(milliseconds)
  in_folder "$work/reference/slowed" /dev/null "$slowed $run_line" || die "the recipe failed under strace: $slowed $run_line"
  slowed_ms=$(($(milliseconds) - start))
fi

# --- Comparisons: each prints one line per difference ------------------------------------------------
# Files that differ between honest runs: times, and the writer's PID and names (compared apart).
# The rest is compared by checksum, a few processes a campaign rather than one per file.
varies() { case $1 in timings.json | report.html | .starcal-lock | .starcal-manifest) return 0 ;; *) return 1 ;; esac; }
expected=$work/expected.sha256  # "<sum>  shard-K/<file>" and "<sum>  campaign/<file>", as a campaign must hold them
allowed=$work/allowed.txt       # every file a recovered campaign may hold, sorted
merged_names=$(cd "$work/reference/whole" && ls -A run.json summary.json frames.csv calibration_*)
{
  for k in $(seq "$shards"); do
    for name in $(ls -A "$work/reference/clean/shard-$k"); do varies "$name" || (cd "$work/reference/clean" && sha256sum "shard-$k/$name"); done
  done
  (cd "$work/reference/whole" && sha256sum $merged_names | sed 's#  #  campaign/#')
} > "$expected"
{
  sed 's/^[^ ]*  //' "$expected"
  for folder in $(seq -f 'shard-%g' "$shards") campaign; do printf '%s\n' "$folder"/{timings.json,report.html,.starcal-lock,.starcal-manifest}; done
} | sort > "$allowed"
recovered_campaign() {  # recovered_campaign DIR: every difference from the references
  local dir=$1 folder
  (cd "$dir" && sha256sum --quiet -c "$expected" 2>&1 | grep -v '^sha256sum: WARNING' || true)
  (cd "$dir" && find shard-* campaign -type f | sort | comm -23 - "$allowed" | sed 's/$/ should not be there/')
  for folder in $(seq -f 'shard-%g' "$shards") campaign; do
    for name in timings.json report.html; do [ -s "$dir/$folder/$name" ] || echo "$folder/$name is missing or empty"; done
  done
  for folder in $(seq -f 'shard-%g' "$shards"); do
    [ "$(sort -u "$dir/$folder/.starcal-manifest" 2> /dev/null)" = "$(sort -u "$work/reference/clean/$folder/.starcal-manifest")" ] ||
      echo "$folder/.starcal-manifest names other files than an uninterrupted shard's"
  done
}
# The references agree: the clean shards' frames are one run's frames, and their merge one run.
problems=$(
  for k in $(seq "$shards"); do
    (cd "$work/reference/clean/shard-$k" && for name in frame_*; do cmp -s "$name" "$work/reference/whole/$name" || echo "shard-$k/$name differs"; done)
  done
  recovered_campaign "$work/reference/clean")
[ -z "$problems" ] || die "the uninterrupted campaign is not one run: $problems"

# --- One campaign: interrupted, recovered, compared ----------------------------------------------------
# Under its own setsid: SIGKILL reaches every process of it at once (a lost machine: parallel and
# every shard it started); SIGTERM reaches parallel's process group (a scheduler's cancel), and
# parallel passes it on to its jobs.
interrupt() {  # interrupt DIR SIGNAL DELAY_MS WRAPPER
  local dir=$1 signal=$2 delay_ms=$3 wrapper=$4
  (cd "$dir" && exec setsid $wrapper bash -c "$run_line" > "$dir/interrupted.log" 2>&1) &
  running=$!
  sleep "$((delay_ms / 1000)).$(printf '%03d' $((delay_ms % 1000)))"
  if [ "$signal" = KILL ]; then kill_all_started_by "$running"; else kill -TERM -- "-$running" 2> /dev/null || true; fi
  wait "$running" 2> /dev/null || true
  # Every process it started gone before its folders are looked at: a shard still writing
  # would hold its folder's lock, and the recovery would rightly refuse it.
  for _ in $(seq 200); do [ -n "$(processes_started_by "$running")" ] || break; sleep 0.05; done
  kill_all_started_by "$running"
  running=""
}
unfinished_shards() { local k; for k in $(seq "$shards"); do [ -e "$1/shard-$k/summary.json" ] || printf '%s ' "$k"; done; }

recovered=0
with_unfinished=0
slowed_campaigns=0
temporaries_slowed=0
temporaries_at_speed=0
echo "interrupted campaigns: $campaigns of $frames frames in $shards shards (seed $seed; uninterrupted: ${campaign_ms} ms," \
  "$([ $slowing = 1 ] && echo "${slowed_ms} ms with fsync slowed by ${fsync_delay_us} us" || echo "fsync never slowed"))"
echo "README, interrupted: $run_line"
echo "README, recovery:    $resume_line"
echo "README, merge:       $merge_line"
begin=$(milliseconds)
for i in $(seq "$campaigns"); do
  dir=$work/campaign-$i
  mkdir -p "$dir"
  signal=$([ $((RANDOM % 2)) = 0 ] && echo KILL || echo TERM)
  wrapper=""
  length_ms=$campaign_ms
  if [ $slowing = 1 ] && [ $((RANDOM % 3)) = 0 ]; then wrapper=$slowed; length_ms=$slowed_ms; slowed_campaigns=$((slowed_campaigns + 1)); fi
  delay_ms=$(((RANDOM * 32768 + RANDOM) % (length_ms + 1)))
  how="SIG$signal after $delay_ms ms of ${length_ms}${wrapper:+, fsync slowed}"
  interrupt "$dir" "$signal" "$delay_ms" "$wrapper" 2> /dev/null  # bash's "Killed" notices
  unfinished=$(unfinished_shards "$dir")
  temporaries=$(cd "$dir" && find . -name '.*.tmp-*' | wc -l)
  [ -z "$unfinished" ] || with_unfinished=$((with_unfinished + 1))
  if [ "$temporaries" -gt 0 ] && [ -n "$wrapper" ]; then temporaries_slowed=$((temporaries_slowed + 1)); fi
  if [ "$temporaries" -gt 0 ] && [ -z "$wrapper" ]; then temporaries_at_speed=$((temporaries_at_speed + 1)); fi
  seen="campaign $i ($how): shards ${unfinished:-none }unfinished, $temporaries temporaries left"
  problems=""
  # parallel prints each job's output whole as it ends: a failed shard's lines are its errors.
  in_folder "$dir" "$dir/resume.log" "$resume_line" ||
    problems+="exit $? from the recovery line; its errors: $(grep -i 'error\|parallel:' "$dir/resume.log" | head -5 | tr '\n' ' ')"$'\n'
  [ -n "$problems" ] || in_folder "$dir" "$dir/merge.log" "$merge_line" ||
    problems+="exit $? from the merge line; it said: $(tail -5 "$dir/merge.log" | tr '\n' ' ')"$'\n'
  [ -n "$problems" ] || problems=$(recovered_campaign "$dir")
  if [ -z "$problems" ]; then
    recovered=$((recovered + 1))
  else
    echo "NOT RECOVERED: $seen"
    printf '%s\n' "$problems" | sed '/^$/d; s/^/  /'
    echo "  the interrupted line said: $(tail -3 "$dir/interrupted.log" | tr '\n' ' ')"
    [ -z "$keep_failed" ] || { mkdir -p "$keep_failed" && cp -a "$dir" "$keep_failed/"; }
  fi
  rm -rf "$dir"
done
elapsed_ms=$(($(milliseconds) - begin))
# Slowing fsync earns its place when its kills leave the temporaries (a file written, not yet
# renamed) that kills at speed rarely do.
echo "kills that left shards unfinished: $with_unfinished of $campaigns; that left temporaries:" \
  "$temporaries_slowed of $slowed_campaigns with fsync slowed, $temporaries_at_speed of $((campaigns - slowed_campaigns)) at speed"
echo "time: $elapsed_ms ms for $campaigns campaigns, $((elapsed_ms / campaigns)) ms a campaign (interruption, recovery, merge, comparison)"
echo "recovered $recovered / $campaigns"
[ "$recovered" -eq "$campaigns" ]
