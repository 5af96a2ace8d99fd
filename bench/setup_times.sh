#!/usr/bin/env bash
# Times the README's two set-up commands as a user runs them: on a fresh clone of this checkout's
# HEAD in a scratch folder (nothing beside it, so no further real frames), the packages already
# installed. Writes the times as JSON for bench/results.sh (which quotes them in docs/results.md).
# Usage: bash bench/setup_times.sh OUT.json
set -euo pipefail
out=$(realpath -m "$1")
top=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
git clone -q "$top" "$work/starcal"
cd "$work/starcal"
commands=()
while IFS= read -r line; do commands+=("$line"); done < <(sed -n '/^## Set-up/,/^## /p' README.md | awk '/^```sh/{f=1;next} /^```/{f=0} f')
[ ${#commands[@]} -eq 2 ] || { echo "bench/setup_times.sh: the README's set-up block does not hold two commands" >&2; exit 1; }
seconds=()
for command in "${commands[@]}"; do
  start=$(date +%s.%N)
  bash -c "$command" > "$work/log.txt" 2>&1 || { tail -20 "$work/log.txt"; echo "bench/setup_times.sh: failed: $command" >&2; exit 1; }
  seconds+=("$(awk -v start="$start" -v end="$(date +%s.%N)" 'BEGIN { printf "%.1f", end - start }')")
done
tests=$(grep -E '^[0-9]+% tests passed' "$work/log.txt" || echo "no ctest summary")
printf '{"commit": "%s", "first_command_s": %s, "second_command_s": %s, "tests": "%s"}\n' \
  "$(git rev-parse --short HEAD)" "${seconds[0]}" "${seconds[1]}" "$tests" > "$out.tmp"
mv "$out.tmp" "$out"
echo "bench/setup_times.sh: ${seconds[0]} s and ${seconds[1]} s ($tests)"
