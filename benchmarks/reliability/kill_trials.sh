#!/usr/bin/env bash
# Kill trials: runs a small job (tum_fr1_desk_9frames through STAGE) once uninterrupted, then N
# times killed with SIGKILL at a random moment (seeded) and resumed with a plain `recon run`;
# every resumed workspace must equal the uninterrupted one (benchmarks/refactor/compare_workspaces.sh,
# timing fields masked: among them cache_features' reuse count and features_timing.tsv, since a
# resume takes the features the killed run finished from the cache) and hold no temporary file.
#   benchmarks/reliability/kill_trials.sh BUILD [N=50] [SEED=1] [STAGE=align_pairs]
# Prints one line per trial and "survived K/N"; exit 0 when all survived.
set -uo pipefail
BUILD=${1:?usage: kill_trials.sh BUILD [N] [SEED] [STAGE]}
N=${2:-50}
SEED=${3:-1}
STAGE=${4:-align_pairs}
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
RECON=$(cd "$BUILD" && pwd)/bin/recon
DATA=${RECON_SHARED_DATA:-$ROOT/../shared/data}/tum_fr1_desk_9frames
if [[ ! -d $DATA ]]; then echo "SKIPPED: ../shared/data/tum_fr1_desk_9frames not found"; exit 0; fi
WORK=$(mktemp -d "${TMPDIR:-/tmp}/recon_kill_XXXXXX")
trap 'rm -rf "$WORK"' EXIT
cp -r "$DATA" "$WORK/data"
cd "$WORK"
# Every run works in $WORK/run/ws (one absolute path: config hashes and job.resolved.yaml hold it);
# the uninterrupted result is moved to $WORK/ref.
mkdir -p run
cat > run/job.yaml <<YAML
schema_version: 1
job: {workspace: ws, threads: 2}
sessions:
  - name: s
    source: tum
    path: ../data
    camera: {fx: 517.3, fy: 516.5, cx: 318.6, cy: 255.3, width: 640, height: 480}
YAML
t0=$(date +%s.%N)
"$RECON" run run/job.yaml --until "$STAGE" --quiet > ref.log 2>&1 || { cat ref.log; exit 1; }
T=$(echo "$(date +%s.%N) - $t0" | bc)
mv run/ws ref
echo "uninterrupted run: ${T} s"
survived=0
for ((k = 0; k < N; k++)); do
  rm -rf run/ws
  # Seeded moment in [0.05 T, 0.95 T].
  at=$(awk -v s="$SEED" -v k="$k" -v t="$T" 'BEGIN{srand(s * 1000 + k); printf "%.3f", t * (0.05 + 0.9 * rand())}')
  "$RECON" run run/job.yaml --until "$STAGE" --quiet > trial.log 2>&1 &
  pid=$!
  sleep "$at"
  kill -9 $pid 2>/dev/null
  wait $pid 2>/dev/null
  left_tmp=$(find run/ws -name '*.tmp.*' 2>/dev/null | wc -l)
  if ! "$RECON" run run/job.yaml --until "$STAGE" --quiet >> trial.log 2>&1; then
    echo "trial $k (kill at $at s): resume FAILED"; tail -5 trial.log; continue
  fi
  tmp_after=$(find run/ws -name '*.tmp.*' | wc -l)
  if diff=$(bash "$ROOT/benchmarks/refactor/compare_workspaces.sh" ref run/ws 2>&1) && [[ $tmp_after -eq 0 ]]; then
    survived=$((survived + 1))
    echo "trial $k (kill at $at s): ok (temporary files left by the kill: $left_tmp, after the resume: 0)"
  else
    echo "trial $k (kill at $at s): DIFFERENT (temporary files after the resume: $tmp_after)"; echo "$diff" | tail -5
  fi
done
echo "survived $survived/$N"
[[ $survived -eq $N ]]
