#!/usr/bin/env bash
# Submit-to-done time of a synthetic job through `recon run --executor slurm` on the one-node
# cluster of scripts/slurm against the same job run locally, and the cost of an array task alone.
#   benchmarks/runtime/slurm_overhead.sh [SESSIONS (2)] [FRAMES (4)] [REPEATS (3)]
# Starts the cluster when it is not running (and stops it again at the end); needs root the first
# time to install the packages (scripts/slurm/slurm_ci.sh install).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=$ROOT/build/bin
SESSIONS=${1:-2} FRAMES=${2:-4} REPEATS=${3:-3}
export SLURM_CONF=$ROOT/scripts/slurm/slurm.conf
"$ROOT/scripts/slurm/slurm_ci.sh" install
started=0
"$ROOT/scripts/slurm/slurm_ci.sh" status | grep -q 'slurmctld: running' || { "$ROOT/scripts/slurm/slurm_ci.sh" start; started=1; }
W=$(mktemp -d /tmp/slurm_overhead.XXXXXX)
trap '[ $started = 1 ] && "$ROOT/scripts/slurm/slurm_ci.sh" stop >/dev/null; rm -rf "$W"' EXIT
now() { date +%s.%N; }
idle() { while [ -n "$(squeue -h)" ]; do sleep 0.1; done; }
{
  echo "schema_version: 1"
  echo "job: {workspace: ws, threads: 1}"
  echo "sessions:"
  for i in $(seq 1 "$SESSIONS"); do
    echo "  - {name: s$i, source: synthetic, synthetic: {preset: middle, trajectory: trail, num_frames: $FRAMES, seed: $i}}"
  done
  echo "stages:"
  echo "  fuse_map: {preview: false}"
} > "$W/job.yaml"
echo "job: $SESSIONS sessions x $FRAMES frames, 6 stages, threads 1; $(nproc) CPUs; repeats $REPEATS"
for r in $(seq 1 "$REPEATS"); do
  rm -rf "$W/ws"; t0=$(now)
  "$BIN/recon" run "$W/job.yaml" --quiet >/dev/null
  t1=$(now); local_s=$(echo "$t1-$t0" | bc)
  rm -rf "$W/ws"; t0=$(now)
  "$BIN/recon" run "$W/job.yaml" --executor slurm >/dev/null
  t1=$(now); idle; t2=$(now)
  printf 'run %d: local %.2f s | slurm: submit returned %.2f s, all done %.2f s\n' "$r" "$local_s" \
    "$(echo "$t1-$t0" | bc)" "$(echo "$t2-$t0" | bc)"
done
# An array task doing nothing: how long N of them take from submission to the end (1 CPU each),
# and a chain of C single-task jobs linked by afterok (the per-stage latency of the chain).
for n in 1 10 40; do
  t0=$(now); sbatch --parsable --array=0-$((n - 1)) -c1 --mem=100M -o /dev/null --wrap true >/dev/null; idle; t1=$(now)
  printf 'array of %2d empty tasks: %.2f s submit-to-done (%.3f s per task)\n' "$n" "$(echo "$t1-$t0" | bc)" \
    "$(echo "($t1-$t0)/$n" | bc -l)"
done
C=6; t0=$(now); dep=""
for i in $(seq 1 $C); do
  id=$(sbatch --parsable -c1 --mem=100M -o /dev/null ${dep:+--dependency=afterok:$dep} --wrap true); dep=$id
done
idle; t1=$(now)
printf 'chain of %d empty jobs (afterok): %.2f s (%.2f s per link)\n' $C "$(echo "$t1-$t0" | bc)" \
  "$(echo "($t1-$t0)/$C" | bc -l)"
