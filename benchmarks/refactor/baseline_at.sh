#!/usr/bin/env bash
# Runs a reference build's recon on a checkout's default job as if it ran in that checkout, and
# copies the workspace to OUT: config hashes cover absolute paths (session path, workspace), so a
# before/after comparison needs both runs at the same paths. A private mount namespace lays an
# empty folder over CHECKOUT/workspace, so a workspace in use there is not touched (needs root).
#   benchmarks/refactor/baseline_at.sh REFERENCE_BIN_DIR CHECKOUT OUT
set -euo pipefail
bin=$(realpath "${1:?reference bin dir}"); tree=$(realpath "${2:?checkout}"); out=${3:?output folder}
scratch=$(mktemp -d)
mkdir -p "$tree/workspace"
unshare -m bash -c "mount --bind '$scratch' '$tree/workspace' && '$bin/recon' run '$tree/config/jobs/default.yaml' --quiet"
rm -rf "$out"; mkdir -p "$(dirname "$out")"; cp -a "$scratch/default" "$out"; rm -rf "$scratch"
echo "baseline_at: $out"
