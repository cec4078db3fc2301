#!/usr/bin/env bash
# Chunks (--items / --merge) of cache_features and filter_correspondences on one synthetic session:
# a whole run, then the same session in K parts per stage and the merge; prints the wall time of
# each merge (process and stage) and compares the two workspaces (timing fields masked).
#   benchmarks/runtime/chunk_merge.sh [FRAMES=60] [CHUNKS=6] [THREADS=2]
set -euo pipefail
frames=${1:-60}
chunks=${2:-6}
threads=${3:-2}
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=$root/build/bin
dir=$(mktemp -d /tmp/recon-chunk-merge.XXXXXX)
trap 'rm -rf "$dir"' EXIT
cat > "$dir/job.yaml" <<YAML
schema_version: 1
job: {workspace: ws, threads: $threads}
sessions:
  - {name: s, source: synthetic, synthetic: {preset: middle, trajectory: trail, num_frames: $frames}}
stages:
  filter_correspondences: {pairs: {mode: window, window: 2}}
YAML
job=$dir/job.yaml
since() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }'; }
t0=$(date +%s.%N)
"$bin/recon" run "$job" --quiet --until filter_correspondences > /dev/null
echo "whole run (extract_frames..filter_correspondences): $(since "$t0") s"
mv "$dir/ws" "$dir/ws_whole"
"$bin/recon" run "$job" --quiet --until extract_frames > /dev/null
pairs=$(/usr/bin/python3 -c "import yaml,sys; print(yaml.safe_load(open(sys.argv[1]))['counts']['pairs'])" \
  "$dir/ws_whole/s/30_correspondences/manifest.yaml")
for stage_items in "cache_features $frames" "filter_correspondences $pairs"; do
  set -- $stage_items
  stage=$1 n=$2
  t0=$(date +%s.%N)
  for ((c = 0; c < chunks; c++)); do
    "$bin/recon" run "$job" --quiet --only "$stage" --items "$((c * n / chunks)):$(((c + 1) * n / chunks - 1))" > /dev/null
  done
  echo "$stage: $n items in $chunks parts: $(since "$t0") s"
  t0=$(date +%s.%N)
  line=$("$bin/recon" run "$job" --quiet --only "$stage" --merge)
  echo "$stage merge: process $(since "$t0") s; stage: $(echo "$line" | awk '{print $4, $5}')"
done
"$root/benchmarks/refactor/compare_workspaces.sh" "$dir/ws_whole/s" "$dir/ws/s" | tail -1
