#!/usr/bin/env bash
# A sharded study on one machine (or several, with parallel's --sshlogin) with GNU parallel:
#   scripts/shard-parallel.sh N OUT -- STUDY-ARGS...
# e.g. scripts/shard-parallel.sh 8 out/paper-10k -- paper --runs 10000 --noise mismatched
# runs the N shards (as many at a time as there are cores), then merges them into OUT.
set -euo pipefail
[ $# -ge 4 ] && [ "$3" = "--" ] || { echo "usage: $0 N OUT -- paper|simulate|compare ARGS..." >&2; exit 2; }
N=$1; OUT=$2; shift 3
BIN=${AUVNAV:-auvnav}
SHARDS="$OUT.shards"
mkdir -p "$SHARDS"
parallel --halt now,fail=1 --jobs "${JOBS:-100%}" "$BIN" "$@" --shard {}/"$N" --out "$SHARDS/{}" --force ::: $(seq 1 "$N")
"$BIN" merge "$SHARDS"/* --out "$OUT"
