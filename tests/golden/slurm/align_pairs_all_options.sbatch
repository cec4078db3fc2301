#!/bin/bash
# rgbd-recon stage align_pairs of job job: array task i runs the session on line i+1 of sessions.txt.
# Written by `recon run --executor slurm`; `recon status` reads what it submitted.
#SBATCH --job-name=recon-align_pairs
#SBATCH --array=0-1
#SBATCH --cpus-per-task=3
#SBATCH --mem=2048M
#SBATCH --output=@WORKSPACE@/slurm/@SUBMISSION@/logs/align_pairs.%a.log
#SBATCH --partition=gpu
#SBATCH --account=proj42
#SBATCH --time=02:00:00
#SBATCH --qos=long
#SBATCH --dependency=aftercorr:101:102
#SBATCH --kill-on-invalid-dep=yes
set -eu
session=$(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" '@WORKSPACE@/slurm/@SUBMISSION@/sessions.txt')
if [ -z "$session" ]; then
  echo "recon: no session for array task $SLURM_ARRAY_TASK_ID in @WORKSPACE@/slurm/@SUBMISSION@/sessions.txt" >&2
  exit 2
fi
# OpenMP follows the allocation (the stage's --threads too).
export OMP_NUM_THREADS="$SLURM_CPUS_PER_TASK"
echo "recon: align_pairs session $session, task ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} on $(hostname), $SLURM_CPUS_PER_TASK CPUs"
exec '@BIN@/recon-align-pairs' --job '@JOB@' --session "$session" --threads "$SLURM_CPUS_PER_TASK" --quiet --set 'stages.align_pairs.fit.max_iterations=7' --set 'sessions.a.frames.last=2' --force
