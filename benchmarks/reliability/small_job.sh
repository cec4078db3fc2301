#!/usr/bin/env bash
# The small whole job the sanitizer runs use (sanitized_job.sh, tsan_openmp.sh): a 30-frame TUM
# fr1/rpy session, the 3DTK uos corridor (three laser scans) and a 6-frame synthetic session.
#   bash benchmarks/reliability/small_job.sh OUT_DIR [THREADS=2]  -> writes OUT_DIR/job.yaml
# Exit 2 (with "SKIPPED: ...") when ../shared/data or one of the two data sets is absent.
set -uo pipefail
cd "$(dirname "$0")/../.."
out=$1
threads=${2:-2}
data=$(realpath ../shared/data 2>/dev/null) || { echo "SKIPPED: ../shared/data not found"; exit 2; }
for s in tum_fr1_rpy_450_649 3dtk_slam6d_example_scans; do
  [ -d "$data/$s" ] || { echo "SKIPPED: ../shared/data/$s not found"; exit 2; }
done
mkdir -p "$out"
cat > "$out/job.yaml" <<JOB
schema_version: 1
job: {name: sanitized, workspace: ws, threads: $threads}
sessions:
  - {name: rpy30, source: tum, path: $data/tum_fr1_rpy_450_649, frames: {first: 0, last: 29}}
  - {name: corridor, source: uos, path: $data/3dtk_slam6d_example_scans}
  - name: synth
    source: synthetic
    synthetic: {preset: middle, trajectory: trail, num_frames: 6}
JOB
