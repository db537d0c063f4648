#!/usr/bin/env bash
# A sharded study as a Slurm job array: one array task per shard, then a merge job that starts
# when every task has succeeded (afterok). Submit with
#   scripts/shard-slurm.sh N OUT -- STUDY-ARGS...
# e.g. scripts/shard-slurm.sh 64 /scratch/paper-1m -- paper --runs 1000000 --noise mismatched
# OUT must be on a file system every node sees. Set SBATCH_* variables (or edit the options)
# for your cluster's partition, account and time limits.
set -euo pipefail
[ $# -ge 4 ] && [ "$3" = "--" ] || { echo "usage: $0 N OUT -- paper|simulate|compare ARGS..." >&2; exit 2; }
N=$1; OUT=$2; shift 3
BIN=${AUVNAV:-auvnav}
SHARDS="$OUT.shards"
mkdir -p "$SHARDS"
ARGS=$(printf ' %q' "$@")
# Slurm numbers array tasks as we ask: 1 … N, which is the shard index.
JOB=$(sbatch --parsable --array=1-"$N" --job-name=auvnav-shard --cpus-per-task="${CPUS:-4}" \
    --output="$SHARDS/slurm-%a.log" \
    --wrap="RAYON_NUM_THREADS=\${SLURM_CPUS_PER_TASK} $BIN$ARGS --shard \${SLURM_ARRAY_TASK_ID}/$N --out $SHARDS/\${SLURM_ARRAY_TASK_ID} --force")
sbatch --parsable --dependency=afterok:"$JOB" --job-name=auvnav-merge --output="$OUT.merge.log" \
    --wrap="$BIN merge $SHARDS/* --out $OUT"
echo "submitted shards as job $JOB (array 1-$N) and their merge into $OUT"
