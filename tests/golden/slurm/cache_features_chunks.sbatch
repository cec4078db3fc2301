#!/bin/bash
# rgbd-recon stage cache_features of job job: array task i computes the session and items on line i+1 of cache_features.chunks.txt.
# Written by `recon run --executor slurm`; `recon status` reads what it submitted.
#SBATCH --job-name=recon-cache_features.chunks
#SBATCH --array=0-2
#SBATCH --cpus-per-task=3
#SBATCH --mem=2048M
#SBATCH --output=@WORKSPACE@/slurm/@SUBMISSION@/logs/cache_features.chunks.%a.log
#SBATCH --dependency=afterany:101:102
#SBATCH --kill-on-invalid-dep=yes
set -eu
line=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" '@WORKSPACE@/slurm/@SUBMISSION@/cache_features.chunks.txt')
session=${line% *}
items=${line##* }
if [ -z "$session" ]; then
  echo "recon: no session for array task $SLURM_ARRAY_TASK_ID in @WORKSPACE@/slurm/@SUBMISSION@/cache_features.chunks.txt" >&2
  exit 2
fi
# OpenMP follows the allocation (the stage's --threads too).
export OMP_NUM_THREADS="$SLURM_CPUS_PER_TASK"
echo "recon: cache_features.chunks session $session, items $items, task ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} on $(hostname), $SLURM_CPUS_PER_TASK CPUs"
exec '@BIN@/recon-cache-features' --job '@JOB@' --session "$session" --threads "$SLURM_CPUS_PER_TASK" --quiet --items "$items" --set 'stages.cache_features.max_failed_fraction=0.2'
