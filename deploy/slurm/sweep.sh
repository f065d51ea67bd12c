#!/usr/bin/env bash
# One shard of an `offboard sweep` as a Slurm array task:
#
#   sbatch --array=0-15 deploy/slurm/sweep.sh OUT_DIR 16 --scenario s.toml --vary controller.f=1:50:1
#   offboard sweep merge OUT_DIR/part-*.json --out target/sweep/merged     # when all are done
#
# Task K of N runs the cases i with i mod N = K and writes OUT_DIR/part-K.json; the merge equals
# the single-process run byte for byte (tests/tests/slurm.rs runs this on a real one-node Slurm).
# OFFBOARD names the binary (default: `offboard` on the PATH).
#SBATCH --job-name=zuo-sweep
#SBATCH --cpus-per-task=1
set -euo pipefail
out="$1"
shards="$2"
shift 2
mkdir -p "$out"
"${OFFBOARD:-offboard}" sweep "$@" --shard "${SLURM_ARRAY_TASK_ID}/${shards}" --json --no-plots \
    > "$out/part-${SLURM_ARRAY_TASK_ID}.json"
