#!/usr/bin/env bash
# `make reproduce`: the paper experiments of config/experiments into workspace/reproduce/, and one
# README.md there with our rows beside the published ones and the command that made each table.
#   bash benchmarks/accuracy/reproduce.sh [BUILD=build] [THREADS=2]
#   REPRODUCE_EXPERIMENTS="paper_far slam6d_stationary" REPRODUCE_OUT=DIR RECON_SET="k=v ..." \
#     bash benchmarks/accuracy/reproduce.sh ...   (a subset of config/experiments into DIR, every run
#     with those --set overrides: tests/e2e/reproduce_test.cc checks the README on such a subset)
#   REPRODUCE_BENCH_ARGS="--rooms 3" ...  (appended to every benchmark experiment's arguments)
# Published figures: seed 000 (RGB-D correspondence refinement), Figs. 5-7 and their text, one
# frame pair per scene (far ~2.5 m, middle ~1.5 m, near ~0.8 m). Seed 001 (slam6d scenarios) shows
# its results as pictures only: its table has no published column. Seeds 004 (laser place
# recognition), 002 (camera / range-sensor calibration) and 001's real laser scans run as benchmark
# programs: an experiment file with "benchmark:" names the program, its "args:", a "title:" and a "note:".
set -euo pipefail
build=${1:-build}
threads=${2:-2}
cd "$(dirname "$0")/../.."
out=${REPRODUCE_OUT:-workspace/reproduce}
mkdir -p "$out"
# The experiments to run: paper_<scene> go to paper_table.sh, slam6d_<scenario> to slam6d_table.sh.
experiments=${REPRODUCE_EXPERIMENTS:-$(ls config/experiments | sed -n 's/\.yaml$//p' | tr '\n' ' ')}
scenes="" scenarios="" programs=""
for e in $experiments; do
  [ -f "config/experiments/$e.yaml" ] || { echo "reproduce: no config/experiments/$e.yaml" >&2; exit 2; }
  if grep -q '^benchmark:' "config/experiments/$e.yaml"; then programs+=" $e"; continue; fi
  case $e in
    paper_*) scenes+=" ${e#paper_}" ;;
    slam6d_*) scenarios+=" ${e#slam6d_}" ;;
    *) echo "reproduce: no table for experiment $e" >&2; exit 2 ;;
  esac
done
t0=$(date +%s)
paper=""
[ -z "$scenes" ] || paper=$(SCENES=$scenes WORKSPACE=$out bash benchmarks/accuracy/paper_table.sh "$build")
t1=$(date +%s)
slam=""
[ -z "$scenarios" ] || slam=$(SCENARIOS=$scenarios WORKSPACE=$out bash benchmarks/accuracy/slam6d_table.sh "$build" "$threads")
t2=$(date +%s)
# One field ("benchmark", "args", "title", "note") of a benchmark experiment's file.
field() { sed -n "s/^$2: *//p" "config/experiments/$1.yaml"; }
declare -A bench_out bench_cmd bench_secs
for e in $programs; do
  program=$(field "$e" benchmark)
  [ -x "$build/bench/$program" ] || { echo "reproduce: $build/bench/$program not built (config/experiments/$e.yaml)" >&2; exit 2; }
  args="$(field "$e" args) ${REPRODUCE_BENCH_ARGS:-}"
  bench_cmd[$e]="$build/bench/$program ${args% }"
  s0=$(date +%s)
  # shellcheck disable=SC2086  # args are words by design
  bench_out[$e]=$(OMP_NUM_THREADS=$threads "$build/bench/$program" $args)
  bench_secs[$e]=$(($(date +%s) - s0))
done
t3=$(date +%s)

# Our first table's rows (medians over each session's consecutive pairs) beside the paper's one pair.
beside=$(printf '%s\n' "$paper" | awk -F'|' '
  BEGIN { pub["far"] = "324 | 317 | 278 | 108"; pub["middle"] = "522 | 517 | 435 | 90"; pub["near"] = "1036 | 1024 | 891 | 456" }
  /^\| (far|middle|near) \|/ && NF == 11 { gsub(/ /, "", $2); gsub(/^ +| +$/, "", $3)
    if (!shown[$2]++) printf "| %s | paper (one pair) | 1 | %s | – |\n", $2, pub[$2]
    printf "| %s | ours: %s |%s|%s|%s|%s|%s|%s|\n", $2, $3, $4, $5, $6, $7, $8, $9 }')

# One picture per session that ran, from its report page (written by recon run at the end):
# "figures EXPERIMENT... FILE-GLOB CAPTION" -> markdown images linking to the session's report.
figures() {
  local glob=$1 caption=$2 e dir img
  shift 2
  for e in "$@"; do
    for dir in "$out/$e"/*/report; do
      img=$(ls "$dir"/$glob 2>/dev/null | head -n 1) || true
      [ -n "$img" ] || continue
      local rel=${dir#"$out"/}
      printf '[![%s: %s %s](%s/%s)](%s/index.html)\n' "$e" "$(basename "$(dirname "$dir")")" "$caption" "$rel" \
        "$(basename "$img")" "$rel"
    done
  done
}

{
  echo "# Reproduced tables"
  echo
  echo "Made by \`make reproduce\` ($(date -u +%Y-%m-%dT%H:%MZ), rgbd-recon $(git describe --always --dirty 2>/dev/null || echo unknown),"
  echo "build \`$build\`). Workspaces: \`$out/<experiment>/\`. Experiments: $(echo $experiments)${RECON_SET:+ (with --set $RECON_SET)}."
  echo
  if [ -n "$scenes" ]; then
  echo "## Correspondence refinement (seed 000):$scenes"
  echo
  echo "Command: \`SCENES=\"${scenes# }\" WORKSPACE=$out bash benchmarks/accuracy/paper_table.sh $build\` ($((t1 - t0)) s)."
  echo "The paper counts one frame pair per scene; ours are medians over each session's consecutive pairs."
  echo
  echo "True-inlier precision: of the matches the three filters keep (with depth in both frames), those the"
  echo "reference motion maps within 2 cm; the paper has no reference poses for its pairs (–)."
  echo
  echo "| scene | rows | pairs | SURF matches | after angle | 3-D pairs | after 3 filters | true-inlier precision after 3 filters |"
  echo "|---|---|---|---|---|---|---|---|"
  printf '%s\n' "$beside"
  echo
  echo "Figures (a correspondence picture per session, kept matches green; each links to the session's report):"
  echo
  figures 'pair_*.png' 'correspondences' $(for sc in $scenes; do echo "paper_$sc"; done)
  echo
  echo "Our full tables (with filter time, and precision / recall against the reference motion):"
  echo
  printf '%s\n' "$paper"
  echo
  fi
  if [ -n "$scenarios" ]; then
  echo "## slam6d scenarios (seed 001)"
  echo
  echo "Command: \`SCENARIOS=\"${scenarios# }\" WORKSPACE=$out bash benchmarks/accuracy/slam6d_table.sh $build $threads\` ($((t2 - t1)) s)."
  echo "Seed 001 presents these scenarios as pictures; it publishes no numbers to put beside ours."
  echo
  printf '%s\n' "$slam"
  echo
  echo "Figures (the refined trajectory from above against the reference; each links to the session's report):"
  echo
  figures 'trajectory_top.png' 'top view' $(for sc in $scenarios; do echo "slam6d_$sc"; done)
  echo
  fi
  for e in $programs; do
  echo "## $(field "$e" title): $e"
  echo
  echo "$(field "$e" note)"
  echo
  echo "Command: \`OMP_NUM_THREADS=$threads ${bench_cmd[$e]}\` (${bench_secs[$e]} s)."
  echo
  printf '%s\n' "${bench_out[$e]}"
  echo
  done
  echo "Wall time of \`make reproduce\` (all tables): $((t3 - t0)) s."
} > "$out/README.md.tmp"
mv "$out/README.md.tmp" "$out/README.md"
echo "reproduce: $out/README.md ($((t3 - t0)) s)"
