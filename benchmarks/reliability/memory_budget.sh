#!/usr/bin/env bash
# The memory budget's estimates (pipeline/core/memory_budget.h) against what each stage really
# takes: every stage of one session run as its own executable (so its peak RSS is its own), with
# the largest estimate it logged and /usr/bin/time's maximum resident set size.
#   bash benchmarks/reliability/memory_budget.sh [BUILD=build] [SESSION=tum_fr1_rpy_450_649] [THREADS=2] [OUT=/tmp/recon-memory]
# The session is a folder of ../shared/data in TUM layout. Prints one markdown row per stage:
# stage, largest estimate (MB) and what it was of, peak RSS (MB), estimate / RSS.
set -euo pipefail
build=$(cd "${1:-build}" && pwd)
session=${2:-tum_fr1_rpy_450_649}
threads=${3:-2}
out=${4:-/tmp/recon-memory}
cd "$(dirname "$0")/../.."
data=$PWD/../shared/data/$session
[ -d "$data" ] || { echo "SKIPPED: ../shared/data/$session not found"; exit 0; }
data=$(cd "$data" && pwd -P)  # as the messages name it
rm -rf "$out"
mkdir -p "$out"
cat > "$out/job.yaml" <<EOF
schema_version: 1
job: {name: memory, workspace: $out/ws, threads: $threads}
sessions:
  - {name: s, source: tum, path: $data}
EOF
printf '| stage | largest estimate (MB) | of | peak RSS (MB) | estimate / RSS |\n|---|---|---|---|---|\n'
for stage in extract_frames cache_features filter_correspondences align_pairs refine_bundle fuse_map; do
  bin=$build/bin/recon-${stage//_/-}
  /usr/bin/time -f '%M' -o "$out/$stage.rss" "$bin" --job "$out/job.yaml" > "$out/$stage.out" 2> "$out/$stage.err" ||
    { echo "| $stage | (failed: see $out/$stage.err) | | | |"; continue; }
  rss_kb=$(tail -1 "$out/$stage.rss")
  line=$(grep -m1 "largest memory estimate" "$out/$stage.err" || true)
  est=$(sed -n 's/.*largest memory estimate \([0-9.]*\) MB.*/\1/p' <<< "$line")
  what=$(sed -n 's/.*MB of the budget [0-9.]* MB: //p' <<< "$line" | sed "s|$data/||; s|$out/ws/||")
  awk -v s="$stage" -v e="${est:-0}" -v w="${what:--}" -v r="$rss_kb" \
    'BEGIN { printf "| %s | %s | %s | %.1f | %s |\n", s, e ? e : "-", w, r / 1024, e ? sprintf("%.2f", e / (r / 1024)) : "-" }'
done
