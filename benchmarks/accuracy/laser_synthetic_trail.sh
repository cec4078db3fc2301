#!/usr/bin/env bash
# A synthetic laser trail (synthetic_laser source: tilting 2-D scanner in the "middle" room, 1 cm
# range noise, exact poses) through all six stages; prints one Markdown row: ATE RMSE of
# align_pairs' odometry (chained pairs) and of refine_bundle's result (50_refined/metrics.json,
# SE(3)-aligned), their ratio, and the worst scan-to-scan error of each against the exact poses.
# The issue's targets: refined ATE <= 0.3x odometry's; scan-to-scan <= 1 cm and <= 0.2 degrees.
#   bash benchmarks/accuracy/laser_synthetic_trail.sh [FRAMES=20] [STEP_M=0.1] [BUILD=build] [WORKSPACE=/tmp/laser_trail]
set -euo pipefail
frames=${1:-20}
step=${2:-0.1}
build=${3:-build}
ws=${4:-/tmp/laser_trail}
cd "$(dirname "$0")/../.."
mkdir -p "$ws"
job=$ws/job.yaml
cat >"$job" <<YAML
schema_version: 1
job: {name: laser_trail, workspace: $ws/ws}
sessions:
  - name: las
    source: synthetic_laser
    synthetic: {preset: middle, trajectory: trail, num_frames: $frames, step_m: $step}
    synthetic_laser: {sensor: tilting_2d, range_sigma_m: 0.01}
YAML
start=$(date +%s)
"$build/bin/recon" run "$job" --threads 2 --quiet >"$ws/run.log" 2>&1 || { echo "run failed: $build/bin/recon run $job"; tail "$ws/run.log"; exit 1; }
secs=$(($(date +%s) - start))
/usr/bin/python3 - "$ws/ws/las" "$frames" "$step" "$secs" <<'PY'
import json, sys
import numpy as np
d, frames, step, secs = sys.argv[1:5]

def read(path):  # TUM lines -> list of 4x4 world_from_cam
    out = []
    for line in open(path):
        if line.startswith('#') or not line.strip():
            continue
        v = [float(x) for x in line.split()]
        x, y, z, w = v[4:8]
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, v[1:4]
        out.append(T)
    return out

def worst_step(est, ref):  # max over consecutive scans of the relative-motion error (cm, deg)
    cm = deg = 0.0
    for k in range(1, len(ref)):
        e = np.linalg.inv(np.linalg.inv(ref[k - 1]) @ ref[k]) @ (np.linalg.inv(est[k - 1]) @ est[k])
        cm = max(cm, 100 * np.linalg.norm(e[:3, 3]))
        deg = max(deg, np.degrees(np.arccos(np.clip((np.trace(e[:3, :3]) - 1) / 2, -1, 1))))
    return cm, deg

ref = read(d + '/10_frames/reference.tum')
odo_cm, odo_deg = worst_step(read(d + '/40_pairwise/trajectory.tum'), ref)
fin_cm, fin_deg = worst_step(read(d + '/50_refined/trajectory.tum'), ref)
j = json.load(open(d + '/50_refined/metrics.json'))
ate_odo, ate_fin = (100 * j[k]['ate']['trans_m']['rmse'] for k in ('odometry', 'final'))
print('| scans | step (m) | ATE odometry (cm) | ATE refined (cm) | ratio | scan-to-scan odometry max (cm / deg) '
      '| scan-to-scan refined max (cm / deg) | wall s |')
print('|---|---|---|---|---|---|---|---|')
print('| %s | %s | %.3f | %.3f | %.2f | %.3f / %.4f | %.3f / %.4f | %s |' %
      (frames, step, ate_odo, ate_fin, ate_fin / ate_odo, odo_cm, odo_deg, fin_cm, fin_deg, secs))
PY
grep -E "^(align_pairs|refine_bundle) " "$ws/run.log" || true
