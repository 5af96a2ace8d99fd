#!/usr/bin/env bash
# starcal on file systems this test mounts: a disk that fills during a run, a pattern cache on a
# full disk, and --out a bind mount of the image folder. The mounts are made in a mount namespace
# of the test's own (root's, else one inside a user namespace), so the machine never sees them;
# where neither may be made, or nothing may be mounted, the test is skipped (exit 77).
# Usage: mounted_folders.sh STARCAL CASE
set -euo pipefail
starcal=$1
case_name=$2
he2016="$(cd "$(dirname "$0")/../.." && pwd)/assets/sensors/he2016.json"

skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }

if [ -z "${STARCAL_IN_MOUNT_NAMESPACE:-}" ]; then
  export STARCAL_IN_MOUNT_NAMESPACE=1
  for enter in "unshare --mount" "unshare --map-root-user --mount"; do
    if $enter true 2>/dev/null; then exec $enter bash "$0" "$@"; fi
  done
  skip "no mount namespace may be made here (unshare is refused)"
fi

work=$(mktemp -d)
mounts=()
cleanup() {
  for point in "${mounts[@]}"; do umount "$point" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
mountTmpfs() {  # mountTmpfs DIR SIZE
  mkdir -p "$1"
  mount -t tmpfs -o "size=$2" tmpfs "$1" 2>/dev/null || skip "a tmpfs cannot be mounted here"
  mounts+=("$1")
}
# Runs starcal, its exit code in $code and its stderr in $work/stderr (shown).
runStarcal() {
  set +e
  "$starcal" "$@" >"$work/stdout" 2>"$work/stderr"
  code=$?
  set -e
  cat "$work/stderr"
}

# The disk fills after a few frames: the run stops at once with one line naming the file, the
# problem and what to do, exit 5; nothing half-written is left; --resume, once there is room,
# keeps the frames written and gives the summary an uninterrupted run gives.
ADiskFullDuringARunStopsItWithOneLineAndResumeFinishesIt() {
  mountTmpfs "$work/disk" 3m
  local out="$work/disk/out" line=(run --quiet --frames 12 --seed 5)
  runStarcal "${line[@]}" --out "$out"
  [ "$code" -eq 5 ] || fail "exit $code, not 5 (an output that could not be written)"
  [ "$(grep -c . "$work/stderr")" -eq 1 ] || fail "not one line on stderr"
  grep -Eq "^starcal: error: $out/frame_[0-9]{4}\.[a-z.]+: no space left on device: free space and rerun the same line with --resume$" \
    "$work/stderr" || fail "the line does not name a frame's file, the problem and what to do"
  [ -z "$(find "$out" -name '.*tmp-*')" ] || fail "temporaries left behind: $(find "$out" -name '.*tmp-*')"
  [ ! -e "$out/summary.json" ] || fail "summary.json written by a run that could not write its frames"
  local complete
  complete=$(find "$out" -name '*.id.json' | wc -l)
  [ "$complete" -ge 1 ] && [ "$complete" -lt 12 ] || fail "$complete frames complete; the disk was meant to fill midway"
  mount -o remount,size=200m "$work/disk"
  runStarcal "${line[@]}" --resume --out "$out"
  [ "$code" -eq 0 ] || fail "--resume exited $code"
  grep -q "\"frames_taken_from_an_earlier_run\": $complete," "$out/timings.json" || fail "--resume did not keep the $complete frames written"
  runStarcal "${line[@]}" --out "$work/whole"
  cmp "$out/summary.json" "$work/whole/summary.json" || fail "the resumed run's summary.json differs from an uninterrupted run's"
  echo "PASS: stopped after $complete frames with one line, exit 5; --resume finished it"
}

# A cache on a full disk: told once for the folder (naming the first file it could not write,
# the proper motions or the pattern database), with the reason; the run completes.
APatternCacheOnAFullDiskIsToldOnceAndTheRunCompletes() {
  mountTmpfs "$work/cache" 64k
  STARCAL_CACHE_DIR="$work/cache" runStarcal run --quiet --frames 3 --seed 5 --save-frames none --out "$work/out"
  [ "$code" -eq 0 ] || fail "exit $code: a cache that cannot be written must not fail the run"
  [ "$(grep -cF "cannot write" "$work/stderr")" -eq 1 ] || fail "not told exactly once: $(cat "$work/stderr")"
  local told="^starcal: warning: cache $work/cache: cannot write the (pattern database|bundled catalog's proper motions) \(no space left on device\); it is rebuilt each run$"
  grep -qE "$told" "$work/stderr" || fail "not told as: $told"
  [ -z "$(find "$work/cache" -name '.*tmp-*')" ] || fail "temporaries left in the cache"
  [ -e "$work/out/summary.json" ] || fail "the run did not complete"
  echo "PASS: told once; the run completed"
}

# --out a bind mount of the --from-images folder (another path, the same folder): refused before
# anything is done, so --force removes none of the frames (the folder is a run's, its manifest
# recording every frame: the force would have emptied it).
ForceIntoABindMountOfTheImageFolderIsRefusedAndRemovesNothing() {
  runStarcal run --quiet --frames 3 --seed 5 --out "$work/images"
  [ "$code" -eq 0 ] || fail "the image folder could not be made"
  mkdir "$work/bind"
  mount --bind "$work/images" "$work/bind" 2>/dev/null || skip "a bind mount cannot be made here"
  mounts+=("$work/bind")
  local before
  before=$(ls -A "$work/images")
  runStarcal run --quiet --from-images "$work/images" --sensor "$he2016" --force --out "$work/bind"
  [ "$code" -eq 3 ] || fail "exit $code, not 3"
  grep -qF -- "$work/bind: --out must be a folder apart from --from-images" "$work/stderr" || fail "not refused as the image folder"
  [ "$(ls -A "$work/images")" = "$before" ] || fail "the image folder changed"
  echo "PASS: refused; the image folder is untouched"
}

case "$case_name" in
  ADiskFullDuringARunStopsItWithOneLineAndResumeFinishesIt | APatternCacheOnAFullDiskIsToldOnceAndTheRunCompletes | \
    ForceIntoABindMountOfTheImageFolderIsRefusedAndRemovesNothing)
    "$case_name" ;;
  *) fail "no such case: $case_name" ;;
esac
