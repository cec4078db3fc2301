#!/usr/bin/env bash
# 7-Scenes colour/depth registration (issue 19): the whole job (depth_registration.yaml) with the depth as
# it is (identity) and registered with the estimated colour_from_depth; prints the estimate and one table
# row per variant (ATE RMSE of odometry / pose graph / final, RPE of odometry per frame).
# Usage: benchmarks/accuracy/depth_registration.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-build}/bin
"$BIN/recon" run benchmarks/accuracy/depth_registration.yaml --quiet || true
/usr/bin/python3 - <<'PY'
import json, os, yaml
ws = "workspace/depth_registration"
cal = os.path.join(ws, "sevenscenes_estimated/05_calibration/extrinsics.yaml")
if os.path.exists(cal):
    c = yaml.safe_load(open(cal))
    t = c["colour_from_depth"]
    print(f"colour_from_depth translation ({t[3]:.4f}, {t[7]:.4f}, {t[11]:.4f}) m, colour fx {c['colour_camera']['fx']:.2f} px, "
          f"stddev rot {c['stddev']['rotation_deg']} deg, trans {c['stddev']['translation_m']} m, rms {c['residuals']['rms_px']:.2f} px")
print("| variant | odometry ATE cm | odometry RPE trans cm/frame | odometry RPE rot deg/frame | pose graph ATE cm | final ATE cm |")
print("|---|---|---|---|---|---|")
for name in ("sevenscenes_identity", "sevenscenes_estimated"):
    met = os.path.join(ws, name, "50_refined/metrics.json")
    if not os.path.exists(met):
        print(f"| {name} | failed | | | | |"); continue
    m = json.load(open(met))
    ate = lambda k: m.get(k, {}).get("ate", {}).get("trans_m", {}).get("rmse")
    rpe = lambda k, q: m.get(k, {}).get("rpe_frames", {}).get(q, {}).get("rmse")
    f = lambda v, s=100: "-" if v is None else f"{v * s:.3f}"
    print(f"| {name} | {f(ate('odometry'))} | {f(rpe('odometry', 'trans_m'))} | {f(rpe('odometry', 'rot_deg'), 1)} | "
          f"{f(ate('pose_graph'))} | {f(ate('final'))} |")
PY
