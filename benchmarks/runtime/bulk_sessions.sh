#!/usr/bin/env bash
# Bulk runs: a job of 4 small synthetic sessions through all stages, one after another
# (--sessions-at-once 1, all threads each) and side by side (auto: min(sessions, threads) at once,
# the threads split), each from a fresh workspace; prints the wall times and checks that both
# workspaces hold the same artifacts (benchmarks/refactor/compare_workspaces.sh).
#   bash benchmarks/runtime/bulk_sessions.sh [BUILD=build] [THREADS=2] [FRAMES=20]
set -euo pipefail
build=${1:-build}
threads=${2:-2}
frames=${3:-20}
cd "$(dirname "$0")/../.."
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
{
  echo "schema_version: 1"
  echo "job: {name: bulk, workspace: ws, threads: $threads}"
  echo "sessions:"
  for t in trail loop trail loop; do
    n=$((${n:-0} + 1))
    echo "  - {name: s$n, source: synthetic, synthetic: {preset: middle, trajectory: $t, num_frames: $frames, seed: $n}}"
  done
  echo "stages:"
  echo "  fuse_map: {preview: false}"
} >"$dir/job.yaml"
run() {  # workspace, flags...
  local ws=$1
  shift
  local t0 t1
  t0=$(date +%s.%N)
  "$build/bin/recon" run "$dir/job.yaml" --quiet --set "job.workspace=$dir/$ws" "$@" >"$dir/$ws.log" 2>&1
  t1=$(date +%s.%N)
  echo "$t1 - $t0" | bc
}
serial=$(run serial --sessions-at-once 1)
side=$(run side)
echo "4 sessions x $frames frames, $threads threads: one after another $serial s, side by side $side s"
grep -h "at once" "$dir/side.log" || true
for s in s1 s2 s3 s4; do
  bash benchmarks/refactor/compare_workspaces.sh "$dir/serial/$s" "$dir/side/$s" >/dev/null ||
    { echo "DIFFERENT artifacts in session $s"; exit 1; }
done
echo "artifacts identical in all 4 sessions"
