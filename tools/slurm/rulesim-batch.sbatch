#!/bin/bash
# A Slurm array running one rulesim batch grid in 8 shards:
#   sbatch tools/slurm/rulesim-batch.sbatch
# Each array task runs `rulesim batch --shards 8`; the shard index comes from
# SLURM_ARRAY_TASK_ID (the count from --shards, or SLURM_ARRAY_TASK_COUNT). A requeued task
# resumes its shard. Merge the shards afterwards with
#   rulesim report results/paper/results-shard-*.csv --out results/paper
#SBATCH --job-name=rulesim-grid
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=04:00:00
#SBATCH --output=results/paper/slurm-%A_%a.log
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"
exec ./target/release/rulesim batch --grid grids/paper.toml --shards 8 --workers 2 \
    --out results/paper --json
