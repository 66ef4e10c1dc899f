#!/usr/bin/env bash
# A sweep of capsule runs as a Slurm job array: each array task runs one shard (the
# cases k with k mod N = I - 1), all into one shared directory; a last job merges the
# shards' tables into runs.csv. Any scheduler (or N terminals) does the same with
# `capflow run SWEEP --out DIR --shard I/N` for I = 1 .. N, then `capflow merge`.
#
#   sbatch --array=1-8 examples/slurm_sweep.sh my_sweep.toml out/my_sweep 8
#   sbatch --dependency=afterok:<array job id> --wrap "capflow merge out/my_sweep --out out/my_sweep"
#
# A task killed by the time limit is continued by resubmitting it: the same command
# with --resume continues its cases from their checkpoints.
#SBATCH --job-name=capflow-sweep
#SBATCH --cpus-per-task=8
#SBATCH --time=24:00:00
set -euo pipefail
sweep=$1 out=$2 shards=$3
i=${SLURM_ARRAY_TASK_ID:?run as a job array: sbatch --array=1-N}
bin=${CAPFLOW:-./target/release/capflow}
if [ -f "$out/runs.shard-$i-of-$shards.csv" ]; then
  "$bin" run --resume "$out" --shard "$i/$shards" --threads "${SLURM_CPUS_PER_TASK:-1}"
else
  "$bin" run "$sweep" --out "$out" --shard "$i/$shards" --threads "${SLURM_CPUS_PER_TASK:-1}"
fi
