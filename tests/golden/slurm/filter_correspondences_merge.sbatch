#!/bin/bash
# rgbd-recon stage filter_correspondences of job job: array task i merges the item parts of the session on line i+1 of sessions.txt.
# Written by `recon run --executor slurm`; `recon status` reads what it submitted.
#SBATCH --job-name=recon-filter_correspondences.merge
#SBATCH --array=0-1
#SBATCH --cpus-per-task=3
#SBATCH --mem=2048M
#SBATCH --output=@WORKSPACE@/slurm/@SUBMISSION@/logs/filter_correspondences.merge.%a.log
#SBATCH --dependency=aftercorr:101,afterany:103
#SBATCH --kill-on-invalid-dep=yes
set -eu
session=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" '@WORKSPACE@/slurm/@SUBMISSION@/sessions.txt')
if [ -z "$session" ]; then
  echo "recon: no session for array task $SLURM_ARRAY_TASK_ID in @WORKSPACE@/slurm/@SUBMISSION@/sessions.txt" >&2
  exit 2
fi
# OpenMP follows the allocation (the stage's --threads too).
export OMP_NUM_THREADS="$SLURM_CPUS_PER_TASK"
echo "recon: filter_correspondences.merge session $session, task ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} on $(hostname), $SLURM_CPUS_PER_TASK CPUs"
exec '@BIN@/recon-filter-correspondences' --job '@JOB@' --session "$session" --threads "$SLURM_CPUS_PER_TASK" --quiet --merge
