#!/usr/bin/env bash
# Stage throughput: runs a stage (forced) several times on a session and prints the median frames/s.
#   benchmarks/stage_throughput.sh BUILD STAGE JOB SESSION [RUNS=3] [THREADS=2] [FRESH=0]
# FRESH=1 deletes the stage's own folder in the benchmark workspace before every run, so per-item
# caches (cache_features' .feat files) cannot serve the run.
# Example (extraction on the shared real session and on the synthetic one):
#   benchmarks/stage_throughput.sh build extract_frames config/jobs/default.yaml tum_fr1_rpy
set -euo pipefail
build=${1:?build dir}; stage=${2:?stage}; job=${3:?job}; session=${4:?session}; runs=${5:-3}; threads=${6:-2}; fresh=${7:-0}
bin="$build/bin/recon"
"$bin" run "$job" --session "$session" --until "$stage" --quiet >/dev/null   # inputs ready
ws=$("$bin" status "$job" --session "$session" | sed -n 's/^session [^ ]* (\(.*\))$/\1/p')
folder=$("$bin" stages | awk -v s="$stage" '$1 == s {print $2}')
times=()
for ((r = 0; r < runs; ++r)); do
  if [[ "$fresh" == 1 && -n "$ws" && -n "$folder" ]]; then rm -rf "${ws:?}/$folder"; fi
  t0=$(date +%s.%N)
  "$bin" run "$job" --session "$session" --only "$stage" --force --threads "$threads" --quiet >/dev/null
  t1=$(date +%s.%N)
  times+=("$(awk -v a="$t0" -v b="$t1" 'BEGIN {printf "%.3f", b - a}')")
done
frames=$(grep -E '^  frames: ' "$ws/10_frames/manifest.yaml" | awk '{print $2}')
median=$(printf '%s\n' "${times[@]}" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
printf '%s %s: %s frames, %d runs, %d threads: median %.2f s = %.1f frames/s (runs: %s)\n' \
  "$stage" "$session" "$frames" "$runs" "$threads" "$median" "$(awk -v f="$frames" -v m="$median" 'BEGIN {print f / m}')" "${times[*]}"
