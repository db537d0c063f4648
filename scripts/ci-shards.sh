#!/usr/bin/env bash
# CI: a real engine running sharded Monte Carlo. GNU parallel runs 8 shards of a small `paper`
# study, of a short `simulate` study and of a short USBL-aided one; `auvnav merge` combines
# them; every merged output file must equal the single-process run's byte for byte (`cmp`;
# neither command writes a wall-time field into its files). Usage: scripts/ci-shards.sh [path/to/auvnav]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-target/release/auvnav}
[ -x "$BIN" ] || cargo build --release --bin auvnav
command -v parallel >/dev/null || { echo "GNU parallel is needed (apt-get install parallel)" >&2; exit 1; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
N=8

same() { # every file of $1 equals the one of $2, and both hold the same files
    (cd "$1" && find . -type f | sort) >"$WORK/a.list"
    (cd "$2" && find . -type f | sort) >"$WORK/b.list"
    cmp "$WORK/a.list" "$WORK/b.list"
    while read -r f; do cmp "$1/$f" "$2/$f"; done <"$WORK/a.list"
    echo "identical: $1 and $2 ($(wc -l <"$WORK/a.list") files)"
}

study() { # name, then the study's arguments
    local name=$1; shift
    local t0=$(date +%s)
    "$BIN" "$@" --out "$WORK/$name-single" >/dev/null
    parallel --halt now,fail=1 "$BIN" "$@" --shard {}/$N --out "$WORK/$name-shard-{}" ::: $(seq 1 $N) >/dev/null
    "$BIN" merge "$WORK/$name"-shard-* --out "$WORK/$name-merged" >/dev/null
    same "$WORK/$name-single" "$WORK/$name-merged"
    echo "$name: $N shards on GNU parallel merged bit for bit in $(( $(date +%s) - t0 )) s"
}

# 1003 runs = 126 chunks of 8 (the last of 3), 15 or 16 chunks a shard.
study paper paper --runs 1003 --seed 5
# The seed's straight run shortened to 20 min, 13 runs = 4 chunks of 4 (so 4 of the 8 shards
# are empty), with the smoother.
sed 's/duration = "15000 s"/duration = "1200 s"/' scenarios/seed-straight.toml >"$WORK/short.toml"
study simulate simulate "$WORK/short.toml" --runs 13 --smooth
# An aided scenario: the USBL survey shortened to one 600 m line (about 7 min), 9 runs = 3
# chunks (5 of the 8 shards empty), with the smoother: the fix metrics (tallies, RMS before
# and after smoothing, CEP50/95 over every epoch of every run) merge bit for bit too.
sed 's/lines = 12, line_length = "2.5 km"/lines = 1, line_length = "0.6 km"/' scenarios/usbl-survey.toml >"$WORK/usbl.toml"
grep -q 'lines = 1,' "$WORK/usbl.toml"
study simulate-usbl simulate "$WORK/usbl.toml" --runs 9 --smooth
