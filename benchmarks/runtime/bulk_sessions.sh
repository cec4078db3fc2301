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
# Both runs in the same folder (config hashes cover the sessions' absolute paths), then moved aside.
run() {  # name, flags...
  local name=$1
  shift
  local t0 t1
  t0=$(date +%s.%N)
  "$build/bin/recon" run "$dir/job.yaml" --quiet "$@" >"$dir/$name.log" 2>&1
  t1=$(date +%s.%N)
  mv "$dir/ws" "$dir/$name"
  echo "$t1 - $t0" | bc
}
serial=$(run serial --sessions-at-once 1)
side=$(run side --sessions-at-once 0)
echo "4 sessions x $frames frames, $threads threads: one after another $serial s, side by side $side s"
for s in s1 s2 s3 s4; do
  bash benchmarks/refactor/compare_workspaces.sh "$dir/serial/$s" "$dir/side/$s" >"$dir/cmp.txt" ||
    { echo "DIFFERENT artifacts in session $s"; cat "$dir/cmp.txt"; exit 1; }
done
echo "artifacts identical in all 4 sessions"
