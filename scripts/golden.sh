#!/usr/bin/env bash
# Record the golden outputs of `auvnav simulate` on every scenarios/*.toml for every filter
# kind (2 runs, seed 1): summary.json whole, nav.csv thinned to at most ~200 rows (every k-th
# row plus the last). tests/golden_simulate.rs reruns the same commands and compares (1e-12
# relative on summary.json numbers, one unit of the last printed digit on nav.csv). Golden
# outputs prove that a refactoring changed nothing; they are not an oracle of correctness.
# Usage: bash scripts/golden.sh [--existing] [BIN]   (default target/release/auvnav)
#   --existing: re-record only the folders already there (the scenario × filter pairs the test
#   has), for a change that moves every output on purpose; without it, every pair anew.
set -euo pipefail
cd "$(dirname "$0")/.."
EXISTING=0
if [ "${1:-}" = "--existing" ]; then EXISTING=1; shift; fi
BIN=${1:-target/release/auvnav}
OUT=tests/golden/simulate
if [ "$EXISTING" = 0 ]; then rm -rf "$OUT"; fi
mkdir -p "$OUT"
tmp=$(mktemp -d)
for sc in scenarios/*.toml; do
  name=$(basename "$sc" .toml)
  for kind in conventional joseph sage-husa vb ud sqrt; do
    d="$OUT/$name--$kind"
    if [ "$EXISTING" = 1 ] && [ ! -d "$d" ]; then continue; fi
    mkdir -p "$d"
    "$BIN" simulate "$sc" --runs 2 --seed 1 --filter "$kind" --out "$tmp/run" > /dev/null
    cp "$tmp/run/summary.json" "$d/summary.json"
    rows=$(($(wc -l < "$tmp/run/nav.csv") - 1))
    stride=$(( (rows + 199) / 200 ))
    awk -v s="$stride" -v n="$rows" 'NR==1 || (NR-2) % s == 0 || NR-1 == n' "$tmp/run/nav.csv" > "$d/nav.csv"
    rm -rf "$tmp/run"
  done
done
rm -rf "$tmp"
du -sh "$OUT"
