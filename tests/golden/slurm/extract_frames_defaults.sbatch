#!/bin/bash
# rgbd-recon stage extract_frames of job job: array task i runs the session on line i+1 of sessions.txt.
# Written by `recon run --executor slurm`; `recon status` reads what it submitted.
#SBATCH --job-name=recon-extract_frames
#SBATCH --array=1
#SBATCH --cpus-per-task=3
#SBATCH --mem=2048M
#SBATCH --output=@WORKSPACE@/slurm/@SUBMISSION@/logs/extract_frames.%a.log
set -eu
session=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" '@WORKSPACE@/slurm/@SUBMISSION@/sessions.txt')
if [ -z "$session" ]; then
  echo "recon: no session for array task $SLURM_ARRAY_TASK_ID in @WORKSPACE@/slurm/@SUBMISSION@/sessions.txt" >&2
  exit 2
fi
# OpenMP follows the allocation (the stage's --threads too).
export OMP_NUM_THREADS="$SLURM_CPUS_PER_TASK"
echo "recon: extract_frames session $session, task ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} on $(hostname), $SLURM_CPUS_PER_TASK CPUs"
exec '@BIN@/recon-extract-frames' --job '@JOB@' --session "$session" --threads "$SLURM_CPUS_PER_TASK" --quiet
