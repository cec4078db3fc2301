#!/usr/bin/env bash
# `make reproduce`: the paper experiments of config/experiments into workspace/reproduce/, and one
# README.md there with our rows beside the published ones and the command that made each table.
#   bash benchmarks/accuracy/reproduce.sh [BUILD=build] [THREADS=2]
# Published figures: seed 000 (RGB-D correspondence refinement), Figs. 5-7 and their text, one
# frame pair per scene (far ~2.5 m, middle ~1.5 m, near ~0.8 m). Seed 001 (slam6d scenarios) shows
# its results as pictures only: its table has no published column.
set -euo pipefail
build=${1:-build}
threads=${2:-2}
cd "$(dirname "$0")/../.."
out=workspace/reproduce
mkdir -p "$out"
t0=$(date +%s)
paper=$(WORKSPACE=$out bash benchmarks/accuracy/paper_table.sh "$build")
t1=$(date +%s)
slam=$(WORKSPACE=$out bash benchmarks/accuracy/slam6d_table.sh "$build" "$threads")
t2=$(date +%s)

# Our first table's rows (medians over each session's consecutive pairs) beside the paper's one pair.
beside=$(printf '%s\n' "$paper" | awk -F'|' '
  BEGIN { pub["far"] = "324 | 317 | 278 | 108"; pub["middle"] = "522 | 517 | 435 | 90"; pub["near"] = "1036 | 1024 | 891 | 456" }
  /^\| (far|middle|near) \|/ && NF == 10 { gsub(/ /, "", $2); gsub(/^ +| +$/, "", $3)
    if (!shown[$2]++) printf "| %s | paper (one pair) | 1 | %s |\n", $2, pub[$2]
    printf "| %s | ours: %s |%s|%s|%s|%s|%s|\n", $2, $3, $4, $5, $6, $7, $8 }')

{
  echo "# Reproduced tables"
  echo
  echo "Made by \`make reproduce\` ($(date -u +%Y-%m-%dT%H:%MZ), rgbd-recon $(git describe --always --dirty 2>/dev/null || echo unknown),"
  echo "build \`$build\`). Workspaces: \`$out/<experiment>/\`."
  echo
  echo "## Correspondence refinement (seed 000): far / middle / near"
  echo
  echo "Command: \`WORKSPACE=$out bash benchmarks/accuracy/paper_table.sh $build\` ($((t1 - t0)) s)."
  echo "The paper counts one frame pair per scene; ours are medians over each session's consecutive pairs."
  echo
  echo "| scene | rows | pairs | SURF matches | after angle | 3-D pairs | after 3 filters |"
  echo "|---|---|---|---|---|---|---|"
  printf '%s\n' "$beside"
  echo
  echo "Our full tables (with filter time, and precision / recall against the reference motion):"
  echo
  printf '%s\n' "$paper"
  echo
  echo "## slam6d scenarios (seed 001)"
  echo
  echo "Command: \`WORKSPACE=$out bash benchmarks/accuracy/slam6d_table.sh $build $threads\` ($((t2 - t1)) s)."
  echo "Seed 001 presents these scenarios as pictures; it publishes no numbers to put beside ours."
  echo
  printf '%s\n' "$slam"
  echo
  echo "Wall time of \`make reproduce\` (both tables): $((t2 - t0)) s."
} > "$out/README.md.tmp"
mv "$out/README.md.tmp" "$out/README.md"
echo "reproduce: $out/README.md ($((t2 - t0)) s)"
