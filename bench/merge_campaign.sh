#!/bin/bash
# `starcal merge` of a campaign too large to render here, simulated: one real shard of
# `run --frames F --shard 1/N` is rendered, and the other N-1 shard folders are made from its
# merge inputs (run.json with their shard, summary.json, frames.csv with their frame range), so
# that merge reads and combines N shards of F/N frames each as it would on a cluster. The
# merged numbers are not a campaign's (every shard holds the same frames' results); the time and
# memory are. Usage: bench/merge_campaign.sh [SHARDS [FRAMES_PER_SHARD [WORK_DIR]]]
# (default 1000 shards of 3000 frames, in a scratch folder that is removed afterwards).
set -euo pipefail
shards=${1:-1000}
per_shard=${2:-3000}
repo=$(cd "$(dirname "$0")/.." && pwd)
starcal="$repo/build/starcal"
work=${3:-$(mktemp -d)}
[ -n "${3:-}" ] || trap 'rm -rf "$work"' EXIT
frames=$((shards * per_shard))
mkdir -p "$work" && cd "$work"
echo "rendering shard 1/$shards ($per_shard of $frames frames)..."
/usr/bin/time -f "shard 1: %e s wall, %U+%S CPU-s, %M kB peak" \
  "$starcal" run --frames "$frames" --seed 7 --save-frames none --quiet --shard "1/$shards" --out shard-1 > /dev/null
du -sh shard-1 | sed 's/^/shard folder: /'
/usr/bin/python3 - "$shards" "$per_shard" <<'PY'
import json, os, sys
shards, per_shard = int(sys.argv[1]), int(sys.argv[2])
identity = json.load(open("shard-1/run.json"))
summary = open("shard-1/summary.json").read()
header, *rows = open("shard-1/frames.csv").read().splitlines()
for k in range(2, shards + 1):
    folder = f"shard-{k}"
    os.makedirs(folder, exist_ok=True)
    identity["shard"] = f"{k}/{shards}"
    json.dump(identity, open(f"{folder}/run.json", "w"))
    open(f"{folder}/summary.json", "w").write(summary)
    begin = (k - 1) * per_shard
    table = [header]
    for offset, row in enumerate(rows):
        fields = row.split(",")
        fields[0] = str(begin + offset)
        fields[1] = "frame_%04d.png" % (begin + offset)
        table.append(",".join(fields))
    open(f"{folder}/frames.csv", "w").write("\n".join(table) + "\n")
PY
echo "merging $shards shards of $per_shard frames ($frames frames)..."
/usr/bin/time -f "merge: %e s wall, %U+%S CPU-s, %M kB peak" "$starcal" merge shard-* --out campaign > merge.txt
grep -E "identification:|joint all|note:" merge.txt | head -3
