#!/usr/bin/env bash
# Cross-session accuracy: the generic job (cross_session.yaml) through refine_bundle, with the
# sensor model estimated per session (the default) and with it fixed at the generic defaults;
# prints one table row per session and variant (ATE RMSE of odometry / pose graph / final, per-frame
# rotation RPE), then the peers on the same extracted frames of every session (cross_session_peers.py:
# OpenCV RgbdOdometry, and Open3D's hybrid odometry with OPEN3D=1) beside our odometry.
# Usage: benchmarks/accuracy/cross_session.sh [BUILD_DIR]   (environment: OPEN3D=1 adds Open3D)
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-build}/bin
JOB=benchmarks/accuracy/cross_session.yaml
run() {  # variant workspace extra-args...
  local ws=$1; shift
  "$BIN/recon" run "$JOB" --until refine_bundle --quiet --set "job.workspace=$PWD/workspace/$ws" "$@" || true
}
run cross_session_estimated
run cross_session_fixed --set stages.align_pairs.sensor_estimate.colour_readout=fixed \
  --set stages.align_pairs.sensor_estimate.depth_noise=fixed --set stages.align_pairs.sensor_estimate.depth_readout=fixed
/usr/bin/python3 - <<'PY'
import json, os, glob, yaml
print("| session | sensor model | readout ms | depth noise 1/m | odometry ATE cm | pose graph cm | final cm | BA | RPE rot/frame deg (odometry, final) |")
print("|---|---|---|---|---|---|---|---|---|")
for ws, label in (("cross_session_estimated", "estimated"), ("cross_session_fixed", "generic defaults")):
    for sdir in sorted(glob.glob(f"workspace/{ws}/*/")):
        name = os.path.basename(sdir.rstrip("/"))
        if not os.path.exists(os.path.join(sdir, "job.resolved.yaml")): continue  # the workspace's report/
        est = os.path.join(sdir, "40_pairwise/sensor_estimate.yaml")
        met = os.path.join(sdir, "50_refined/metrics.json")
        if not os.path.exists(met):
            print(f"| {name} | {label} | | | failed or no reference | | | | |"); continue
        e = yaml.safe_load(open(est)) if os.path.exists(est) else {}
        m = json.load(open(met))
        def ate(k): return m.get(k, {}).get("ate", {}).get("trans_m", {}).get("rmse")
        def rot(k): return m.get(k, {}).get("rpe_frames", {}).get("rot_deg", {}).get("rmse")
        f = lambda v, s=100: "-" if v is None else f"{v * s:.2f}"
        r = e.get("colour_readout_s", {}); n = e.get("depth_sigma_coeff_per_m", {})
        rf = os.path.join(sdir, "50_refined/refinement.yaml")  # refine_bundle's check (graph_consistency.h)
        ba = (yaml.safe_load(open(rf)) or {}).get("bundle_adjustment", {}) if os.path.exists(rf) else {}
        ba_s = "-" if not ba else ("kept" if ba.get("kept") else "rejected")
        print(f"| {name} | {label} | {f(r.get('value'), 1e3)}{'' if r.get('estimated') else ' (kept)'} | "
              f"{n.get('value', 0):.4f}{'' if n.get('estimated') else ' (kept)'} | {f(ate('odometry'))} | "
              f"{f(ate('pose_graph'))} | {f(ate('final'))} | {ba_s} | {f(rot('odometry'), 1)}, {f(rot('final'), 1)} |")
PY
PEER=${1:-build}/bench/opencv_rgbd_odometry
if [[ ! -x "$PEER" ]]; then  # standalone build of the peer (benchmarks/peers/CMakeLists.txt)
  cmake -S benchmarks/peers -B "${1:-build}/peers" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "${1:-build}/peers" -j2 >/dev/null
  PEER=${1:-build}/peers/opencv_rgbd_odometry
fi
echo
/usr/bin/python3 benchmarks/accuracy/cross_session_peers.py --recon "$BIN/recon" --peer "$PEER" \
  ${OPEN3D:+--open3d} workspace/cross_session_estimated
