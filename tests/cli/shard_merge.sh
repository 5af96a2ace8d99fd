#!/usr/bin/env bash
# A campaign split across machines gives the numbers of one run: 4 shards (`run --shard K/N`)
# merged with `starcal merge` write summary.json and every calibration byte for byte as one run
# of the same frames. Merging refuses a missing or repeated shard and a shard of another run.
set -euo pipefail
starcal=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
"$starcal" run --frames 14 --seed 21 --quiet --out whole > /dev/null
for k in 1 2 3 4; do "$starcal" run --frames 14 --seed 21 --shard "$k/4" --quiet --out "shard$k" > /dev/null; done
"$starcal" merge shard1 shard2 shard3 shard4 --out merged > /dev/null
status=0
for file in whole/summary.json whole/calibration_*.json whole/calibration_*.yaml; do
  name=$(basename "$file")
  cmp -s "$file" "merged/$name" || { echo "FAIL: merged/$name differs from one run's"; status=1; }
done
[ "$(ls shard1/*.id.json | wc -l)" -eq 3 ] || { echo "FAIL: shard 1/4 of 14 frames should hold frames 0-2"; status=1; }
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
