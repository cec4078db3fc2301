#!/usr/bin/env bash
# All on-demand benchmarks: google-benchmark runtime programs, accuracy tables, stage throughput.
set -uo pipefail
build=${1:-build}
cd "$(dirname "$0")/.."
for b in "$build"/bench/*_bench; do
  [[ -x "$b" ]] || continue
  echo "== $b"; "$b" --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
done
for a in "$build"/bench/*; do
  [[ -x "$a" && "$a" != *_bench ]] || continue
  echo "== $a"; "$a"
done
for s in synthetic_middle_trail tum_fr1_rpy; do
  benchmarks/stage_throughput.sh "$build" extract_frames config/jobs/default.yaml "$s" 3 2 || true
  benchmarks/stage_throughput.sh "$build" cache_features config/jobs/default.yaml "$s" 3 2 || true
done
