#!/usr/bin/env bash
# The slam6d scenarios (seed 001: stationary, known motion, trail, loop; synthetic with exact
# ground truth, real where ../shared has it): runs config/experiments/slam6d_*.yaml up to
# refine_bundle and prints one table of ATE RMSE for odometry only, pose graph, and pose graph +
# bundle adjustment, with the loop counts, from each session's 50_refined/metrics.json + manifest.
#   bash benchmarks/accuracy/slam6d_table.sh [BUILD=build] [THREADS=2]
#   WORKSPACE=workspace/reproduce bash benchmarks/accuracy/slam6d_table.sh   (workspaces under that folder)
#   SCENARIOS="stationary" RECON_SET="k=v ..." ...   (a subset, with extra --set overrides)
set -euo pipefail
build=${1:-build}
threads=${2:-2}
cd "$(dirname "$0")/../.."
ws_root=${WORKSPACE:-workspace}
[[ "$ws_root" = /* ]] || ws_root=$PWD/$ws_root
extra=()
for kv in ${RECON_SET:-}; do extra+=(--set "$kv"); done
jobs=()
if [ -n "${SCENARIOS:-}" ]; then
  for s in $SCENARIOS; do jobs+=("config/experiments/slam6d_$s.yaml"); done
else
  jobs=(config/experiments/slam6d_*.yaml)
fi
printf '| scenario | session | frames | loops accepted / active | ATE odometry (cm) | pose graph (cm) | PG + BA (cm) | refine_bundle s |\n'
printf '|---|---|---|---|---|---|---|---|\n'
for job in "${jobs[@]}"; do
  scenario=$(basename "$job" .yaml)
  scenario=${scenario#slam6d_}
  ws=$ws_root/$(basename "$job" .yaml)
  "$build/bin/recon" run "$job" --set "job.workspace=$ws" ${extra[@]+"${extra[@]}"} --until refine_bundle --threads "$threads" --quiet \
    >/dev/null 2>&1 ||
    echo "| $scenario | (run failed: $build/bin/recon run $job --until refine_bundle) | | | | | | |"
  for dir in "$ws"/*/50_refined; do
    [ -f "$dir/manifest.yaml" ] || continue
    /usr/bin/python3 - "$scenario" "$dir" <<'PY'
import json, sys, re
scenario, d = sys.argv[1], sys.argv[2]
session = d.split('/')[-2]
m = open(d + '/manifest.yaml').read()
def count(k, fmt='%s'):
    r = re.search(r'^\s*' + k + r':\s*([0-9.]+)', m, re.M)
    return fmt % float(r.group(1)) if r and fmt != '%s' else r.group(1) if r else '-'
try:
    j = json.load(open(d + '/metrics.json'))
    ate = ['%.2f' % (100 * j[k]['ate']['trans_m']['rmse']) for k in ('odometry', 'pose_graph', 'final')]
except (OSError, KeyError):
    ate = ['-'] * 3
print('| %s | %s | %s | %s / %s | %s | %s | %s | %s |' % (scenario, session, count('frames'), count('loops_accepted'),
      count('loops_active'), ate[0], ate[1], ate[2], count('total', '%.2f')))
PY
  done
done
