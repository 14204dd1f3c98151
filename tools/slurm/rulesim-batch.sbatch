#!/bin/bash
# A Slurm array running one rulesim batch grid in 8 shards:
#   sbatch tools/slurm/rulesim-batch.sbatch
# Each array task runs `rulesim batch --shards 8`; the shard index comes from
# SLURM_ARRAY_TASK_ID (the count from --shards, or SLURM_ARRAY_TASK_COUNT). A requeued task
# resumes its shard. Merge the shards afterwards with
#   rulesim report results/paper/results-shard-*.csv --out results/paper
# With evaluation daemons instead (one long-running `rulesim evald` per node, jobs submitted
# as they come): start one per node with its own data folder, e.g. in an sbatch of its own
#   srun rulesim evald --instance evald-$SLURM_NODEID --data-dir $SCRATCH/evald-$SLURM_NODEID
# and submit shard i of n to node i's daemon, from that node:
#   rulesim jobs submit grids/paper.toml --shard i/n --daemon evald-i
# then merge the results-shard-*.csv of every daemon's job folder with `rulesim report`.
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
