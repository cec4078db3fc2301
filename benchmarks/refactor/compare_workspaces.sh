#!/usr/bin/env bash
# Compares two workspaces of the same job file by file: every artifact must be byte-identical,
# except in manifest.yaml the fields that vary run to run (created_utc, timings_s) and the
# digests that include them (digest, inputs). Prints each difference; exit 0 when none.
#   benchmarks/refactor/compare_workspaces.sh WORKSPACE_A WORKSPACE_B
set -uo pipefail
a=${1:?workspace A}; b=${2:?workspace B}
strip_manifest() {  # drop the run-dependent blocks of a manifest
  awk '/^(created_utc|digest):/ {next}
       /^(timings_s|inputs):/ {skip=1; next}
       skip && /^[^ ]/ {skip=0}
       !skip {print}' "$1"
}
diffs=0; same=0
while IFS= read -r rel; do
  fa="$a/$rel"; fb="$b/$rel"
  if [[ ! -f "$fb" ]]; then echo "only in A: $rel"; diffs=$((diffs+1)); continue; fi
  if [[ "$(basename "$rel")" == manifest.yaml ]]; then
    if ! cmp -s <(strip_manifest "$fa") <(strip_manifest "$fb"); then
      echo "differs (manifest beyond timings): $rel"; diff <(strip_manifest "$fa") <(strip_manifest "$fb") | head -10
      diffs=$((diffs+1)); continue
    fi
  elif ! cmp -s "$fa" "$fb"; then
    echo "differs: $rel"; diffs=$((diffs+1)); continue
  fi
  same=$((same+1))
done < <(cd "$a" && find . -type f | sort)
while IFS= read -r rel; do
  [[ -f "$a/$rel" ]] || { echo "only in B: $rel"; diffs=$((diffs+1)); }
done < <(cd "$b" && find . -type f | sort)
echo "compare_workspaces: $same files identical, $diffs differ"
[[ $diffs -eq 0 ]]
