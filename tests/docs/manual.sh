#!/usr/bin/env bash
# The README is a manual and docs/ speak of the project alone:
# - README.md has at most 350 lines, and the photographs' command (--from-images) comes within
#   its first 40;
# - no "session", "issue N" or ../shared (files a user does not have) in README.md or docs/;
# - every figure the README quotes is measured: a bold text holding a digit (**3 min 10 s**) and
#   every line of a ```text block (console output) appear verbatim in docs/results.md, which
#   bench/results.sh writes from the evaluations' own outputs.
# Usage: manual.sh <checkout>
set -uo pipefail
top=$1
readme=$top/README.md
results=$top/docs/results.md
status=0
fail() { printf 'FAIL: %s\n' "$*"; status=1; }

lines=$(wc -l < "$readme")
[ "$lines" -le 350 ] || fail "README.md has $lines lines, more than 350"
first=$(grep -n -- '--from-images' "$readme" | head -1 | cut -d: -f1)
[ -n "$first" ] && [ "$first" -le 40 ] || fail "the first --from-images command is at line ${first:-none}, not within 40"

log=$(grep -nHEi '\bsessions?\b|\bissues? #?[0-9]|\.\./shared' "$readme" "$top"/docs/*.md)
[ -z "$log" ] || fail "README.md or docs/ read like a log or name files a user lacks:"$'\n'"$log"

[ -f "$results" ] || fail "no docs/results.md (bench/results.sh writes it)"
while IFS= read -r figure; do
  [ -z "$figure" ] && continue
  grep -qF -- "$figure" "$results" || fail "README quotes '$figure', which docs/results.md does not hold"
done < <(grep -o '\*\*[^*]*[0-9][^*]*\*\*' "$readme" | sed 's/^\*\*//; s/\*\*$//')
while IFS= read -r output_line; do
  [[ -z "$output_line" || "$output_line" =~ ^[[:space:]]*\.\.\.$ ]] && continue  # an elision
  grep -qF -- "$output_line" "$results" || fail "README shows the output line '$output_line', which docs/results.md does not hold"
done < <(awk '/^```text/{f=1;next} /^```/{f=0} f' "$readme")

[ $status -eq 0 ] && echo "PASS: README.md is a manual of $lines lines; its figures are docs/results.md's"
exit $status
