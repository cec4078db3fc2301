#!/usr/bin/env bash
# Issue 16, "estimated readout time and depth-noise coefficient within 20% of what a sweep finds
# best": per session, the odometry ATE (40_pairwise/trajectory.tum against 10_frames/reference.tum)
# at fixed colour readout times (depth readout tied to it, noise fixed at the session's estimate)
# and at fixed depth-noise coefficients (readout fixed at the estimate), beside align_pairs' own
# estimate (40_pairwise/sensor_estimate.yaml of the default run). The sweep's optimum is the
# minimum of a parabola through the best grid value and its neighbours.
# The grids are fixed here, not centred on any estimate. A session's sensor_timing / sensor_noise
# enter through the frame index, so every value reruns extract_frames and align_pairs alone
# (--only; features and correspondences do not depend on them).
# Usage: [READOUTS_MS="0 10 ..."] [NOISES="0.004 ..."] [APPEND=1] benchmarks/accuracy/sensor_sweep.sh [BUILD_DIR] [SESSION...]
#   (APPEND=1 keeps the rows of an earlier, interrupted sweep in the workspace's sweep.tsv and its
#   estimate, and runs only the values given)
#   (default sessions: tum_fr1_rpy_450_649 tum_fr1_desk_9frames; workspace $SWEEP_WS or workspace/sensor_sweep)
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${1:-build}/bin
shift || true
SESSIONS=("$@")
[[ ${#SESSIONS[@]} -gt 0 ]] || SESSIONS=(tum_fr1_rpy_450_649 tum_fr1_desk_9frames)
JOB=benchmarks/accuracy/cross_session.yaml
WS=${SWEEP_WS:-$PWD/workspace/sensor_sweep}
READOUTS_MS=${READOUTS_MS:-0 10 20 25 30 35 40 50 60}  # or a subset of the grid from the environment
NOISES=${NOISES:-0.004 0.008 0.012 0.016 0.020 0.024 0.032}
EST=stages.align_pairs.sensor_estimate
OUT=$WS/sweep.tsv
mkdir -p "$WS"
[[ -s $OUT && -n ${APPEND:-} ]] || echo -e "# session\tparameter\tvalue\todometry_ate_m\trot_rpe_deg" >"$OUT"
score() {  # session parameter value
  local d=$WS/$1
  "$BIN/recon" eval "$d/40_pairwise/trajectory.tum" "$d/10_frames/reference.tum" --json "$WS/eval.json" >/dev/null
  /usr/bin/python3 -c "import json,sys; e=json.load(open(sys.argv[1])); print('$1\t$2\t$3\t%.6f\t%.4f' % (e['ate']['trans_m']['rmse'], e['rpe_frames']['rot_deg']['rmse']))" \
    "$WS/eval.json" | tee -a "$OUT"
}
for s in "${SESSIONS[@]}"; do
  run() { "$BIN/recon" run "$JOB" --session "$s" --quiet --set "job.workspace=$WS" "$@" >>"$WS/log.txt" 2>&1; }
  R=$(awk -F'\t' -v s="$s" '$1 == s && $2 == "estimate_readout_s" {v = $3} END {print v}' "$OUT")
  C=$(awk -F'\t' -v s="$s" '$1 == s && $2 == "estimate_noise_per_m" {v = $3} END {print v}' "$OUT")
  if [[ -z ${APPEND:-} || -z $R || -z $C ]]; then
    run --until align_pairs  # the estimate: the cross-session job's default run
    read -r R C < <(/usr/bin/python3 -c "import yaml,sys; e=yaml.safe_load(open(sys.argv[1])); \
print(e['colour_readout_s']['value'], e['depth_sigma_coeff_per_m']['value'])" "$WS/$s/40_pairwise/sensor_estimate.yaml")
    score "$s" estimate_readout_s "$R"
    score "$s" estimate_noise_per_m "$C"
  fi
  fixed=(--set "$EST.colour_readout=fixed" --set "$EST.depth_noise=fixed" --set "$EST.depth_readout=fixed")
  # One sweep point: both stages with readout $1 s and noise $2 /m fixed.
  run_fixed() {
    for st in extract_frames align_pairs; do
      run --only $st "${fixed[@]}" --set "sessions.$s.sensor_timing={colour_readout_s: $1, depth_readout_s: $1}" \
        --set "sessions.$s.sensor_noise={depth_sigma_coeff_per_m: $2}"
    done
  }
  for ms in $READOUTS_MS; do
    r=$(/usr/bin/python3 -c "print($ms / 1000)")
    run_fixed "$r" "$C"
    score "$s" readout_s "$r"
  done
  for c in $NOISES; do
    run_fixed "$R" "$c"
    score "$s" noise_per_m "$c"
  done
done
/usr/bin/python3 - "$OUT" <<'PY'
import sys
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1]) if not l.startswith("#")]
def optimum(pts):  # parabola through the best grid point and its neighbours (an end point stays)
    pts = sorted(pts); k = min(range(len(pts)), key=lambda i: pts[i][1])
    if k == 0 or k == len(pts) - 1: return pts[k][0]
    (x0, y0), (x1, y1), (x2, y2) = pts[k - 1], pts[k], pts[k + 1]
    d = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d
    b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d
    return -b / (2 * a) if a > 0 else pts[k][0]
print("| session | parameter | estimate | odometry ATE at the estimate cm | sweep: best grid value (ATE cm) | sweep optimum (parabola) | estimate / optimum |")
print("|---|---|---|---|---|---|---|")
for s in dict.fromkeys(r[0] for r in rows):
    for p, e, unit, scale in (("readout_s", "estimate_readout_s", "ms", 1e3), ("noise_per_m", "estimate_noise_per_m", "1/m", 1)):
        pts = [(float(r[2]), float(r[3])) for r in rows if r[0] == s and r[1] == p]
        est = [r for r in rows if r[0] == s and r[1] == e]
        if not pts or not est: continue
        ev, ea = float(est[0][2]), float(est[0][3])
        bx, by = min(pts, key=lambda q: q[1]); o = optimum(pts)
        ratio = f"{ev / o:.2f}" if o > 0 else "-"
        print(f"| {s} | {p} | {ev * scale:.4g} {unit} | {100 * ea:.3f} | {bx * scale:.4g} {unit} ({100 * by:.3f}) | "
              f"{o * scale:.4g} {unit} | {ratio} |")
PY
