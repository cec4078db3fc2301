#!/usr/bin/python3
"""Where the per-frame rotation error of a session comes from (issue 16: per-frame rotation RPE).

    rotation_error_sources.py SESSION_WORKSPACE [--groundtruth GT.txt] [--worst 10]

SESSION_WORKSPACE: one session folder of a workspace after refine_bundle (10_frames, 40_pairwise,
50_refined). Per consecutive pair of frames: the rotation error (deg) of the odometry edge, of the
pose graph and of the final trajectory against 10_frames/reference.tum (the TUM protocol: the
ground-truth pose nearest each frame stamp, as `recon eval` and metrics.json use). With
--groundtruth (the session's full-rate ground-truth file, e.g. TUM groundtruth.txt) also against
the ground truth interpolated at the frame stamps (slerp / linear), which separates the error of
the estimate from the reference's own sampling error (a 100 Hz reference is up to 5 ms from a
frame: at fr1's angular rates that alone is tenths of a degree per pair).
Prints the RMSE per stage and reference, the error's split into the part along the ground-truth
rotation axis and the part across it, the rotation scale (see scale()), its correlation with the pair's angular rate, inliers and
inlier RMSE (edges.tsv), and the worst pairs.
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "peers"))
from summarize import pose, read_tum  # noqa: E402


def log_so3(R):
    c = max(-1.0, min(1.0, (np.trace(R) - 1) / 2))
    a = math.acos(c)
    if a < 1e-12:
        return np.zeros(3)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * math.sin(a))
    return a * w


def interpolated_gt(path, stamps):
    rows = [l.split() for l in open(path) if l.strip() and not l.startswith("#")]
    t = np.array([float(r[0]) for r in rows])
    p = np.array([[float(v) for v in r[1:4]] for r in rows])
    q = np.array([[float(v) for v in r[4:8]] for r in rows])
    out = {}
    for s in stamps:
        k = int(np.searchsorted(t, s))
        if k <= 0 or k >= len(t) or t[k] - t[k - 1] > 0.05:
            continue
        a = (s - t[k - 1]) / (t[k] - t[k - 1])
        q0, q1 = q[k - 1], q[k]
        if np.dot(q0, q1) < 0:
            q1 = -q1
        qa = (1 - a) * q0 + a * q1  # nlerp: within 10 ms the difference to slerp is negligible
        out["%.6f" % s] = pose((1 - a) * p[k - 1] + a * p[k], qa)
    return out


def pair_errors(est, ref):
    """Per consecutive pair of est (list of (t, T)): (t0, t1, err_deg, along_deg, across_deg, gt_rot_deg)."""
    out = []
    for k in range(1, len(est)):
        a, b = "%.6f" % est[k - 1][0], "%.6f" % est[k][0]
        if a not in ref or b not in ref:
            continue
        G = np.linalg.inv(ref[a]) @ ref[b]
        E = np.linalg.inv(est[k - 1][1]) @ est[k][1]
        D = E[:3, :3] @ G[:3, :3].T  # as evaluate_rpe.py: (E_k^-1 E_m)(G_k^-1 G_m)^-1
        d = log_so3(D)
        g = log_so3(G[:3, :3])
        n = np.linalg.norm(g)
        along = float(np.dot(d, g / n)) if n > 1e-9 else 0.0
        across = float(np.linalg.norm(d - (along * g / n if n > 1e-9 else 0)))
        out.append((a, b, math.degrees(np.linalg.norm(d)), math.degrees(along), math.degrees(across),
                    math.degrees(n), est[k][0] - est[k - 1][0]))
    return out


def scale(pe):
    """Estimated / reference rotation summed over the pairs, along the reference axis: < 1 = the
    estimate turns too little (a bias the per-pair RMSE hides and the trajectory accumulates)."""
    g = sum(x[5] for x in pe)
    return 1 + sum(x[3] for x in pe) / g if g > 0 else float("nan")


def rmse(v):
    return float(np.sqrt(np.mean(np.square(v)))) if len(v) else float("nan")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("session")
    p.add_argument("--groundtruth")
    p.add_argument("--worst", type=int, default=10)
    p.add_argument("--shifts-ms", default="", help="e.g. -10,-5,0,5,10: the odometry against the ground truth "
                   "interpolated at stamp + shift (needs --groundtruth)")
    p.add_argument("--extra", action="append", default=[], help="LABEL=TRAJ.tum: another trajectory (a peer's)")
    a = p.parse_args()
    s = a.session
    ref_list = read_tum(os.path.join(s, "10_frames", "reference.tum"))
    refs = {"nearest": {"%.6f" % t: T for t, T in ref_list}}
    trajs = {"odometry": os.path.join(s, "40_pairwise", "trajectory.tum"),
             "pose graph": os.path.join(s, "50_refined", "trajectory_pose_graph.tum"),
             "final": os.path.join(s, "50_refined", "trajectory.tum")}
    trajs = {k: read_tum(v) for k, v in trajs.items() if os.path.exists(v)}
    for x in a.extra:
        label, path = x.split("=", 1)
        trajs[label] = read_tum(path)
    if a.groundtruth:
        refs["interpolated"] = interpolated_gt(a.groundtruth, [t for t, _ in trajs["odometry"]])
        # A perfect estimate (the ground truth at the frame times) scored as metrics.json scores: the
        # floor the nearest-sample reference puts under any trajectory's RPE.
        trajs["ground truth at the frame times"] = sorted((float(k), T) for k, T in refs["interpolated"].items())
    edges = {}
    ids = {}
    for l in open(os.path.join(s, "10_frames", "frames.tsv")):
        if not l.startswith("#"):
            f = l.split("\t")
            ids["%.6f" % float(f[1])] = int(f[0])
    for l in open(os.path.join(s, "40_pairwise", "edges.tsv")):
        if not l.startswith("#"):
            f = l.rstrip("\n").split("\t")
            edges[(int(f[0]), int(f[1]))] = (f[4], int(f[6]), float(f[10]))
    print("| trajectory | reference | pairs | rot RPE rmse deg | along gt axis rmse | across rmse | "
          "rotation scale | corr(err, gt rate) | corr(err, 1/inliers) | corr(err, inlier rmse) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    per = {}
    for tn, est in trajs.items():
        for rn, ref in refs.items():
            if tn.startswith("ground truth") and rn == "interpolated":
                continue  # zero by construction
            pe = pair_errors(est, ref)
            per[(tn, rn)] = pe
            err = np.array([x[2] for x in pe])
            rate = np.array([x[5] / max(x[6], 1e-6) for x in pe])
            inl, irm = [], []
            for x in pe:
                e = edges.get((ids.get(x[0], -1), ids.get(x[1], -1)), ("?", 0, 0.0))
                inl.append(1.0 / max(e[1], 1))
                irm.append(e[2])
            c = lambda u: float(np.corrcoef(err, u)[0, 1]) if len(err) > 2 and np.std(u) > 0 else float("nan")
            print(f"| {tn} | {rn} | {len(pe)} | {rmse(err):.3f} | {rmse([x[3] for x in pe]):.3f} | "
                  f"{rmse([x[4] for x in pe]):.3f} | {scale(pe):.3f} | {c(rate):.2f} | {c(np.array(inl)):.2f} | {c(np.array(irm)):.2f} |")
    if a.groundtruth and a.shifts_ms:
        print("\n| shift ms | odometry rot RPE rmse deg against the ground truth at stamp + shift |\n|---|---|")
        for ms in [float(x) for x in a.shifts_ms.split(",")]:
            odo = trajs["odometry"]
            shifted = interpolated_gt(a.groundtruth, [t + ms / 1e3 for t, _ in odo])
            ref = {"%.6f" % (float(k) - ms / 1e3): T for k, T in shifted.items()}
            print(f"| {ms:+g} | {rmse([x[2] for x in pair_errors(odo, ref)]):.3f} |")
    rates = np.array([x[5] / max(x[6], 1e-6) for x in per[("odometry", "nearest")]])
    if len(rates):
        print(f"\nReference angular rate between consecutive frames: mean {rates.mean():.1f}, "
              f"rms {np.sqrt(np.mean(rates ** 2)):.1f}, max {rates.max():.1f} deg/s")
    if a.groundtruth:
        gt_t = np.array([float(l.split()[0]) for l in open(a.groundtruth) if l.strip() and not l.startswith("#")])
        dt = np.array([np.min(np.abs(gt_t - t)) for t, _ in ref_list])
        print(f"Nearest ground-truth sample from the frame stamps: rms {1e3 * np.sqrt(np.mean(dt ** 2)):.2f} ms, "
              f"max {1e3 * dt.max():.2f} ms")
    rn = "interpolated" if "interpolated" in refs else "nearest"
    pe = per[("odometry", rn)]
    if a.worst <= 0:
        return
    print(f"\nWorst {a.worst} odometry pairs against the {rn} reference:")
    print("| pair | err deg | along | across | gt rotation deg | method | inliers | inlier rmse cm | final err deg |")
    print("|---|---|---|---|---|---|---|---|---|")
    fin = {(x[0], x[1]): x[2] for x in per.get(("final", rn), [])}
    for x in sorted(pe, key=lambda x: -x[2])[:a.worst]:
        i, j = ids.get(x[0], -1), ids.get(x[1], -1)
        e = edges.get((i, j), ("?", 0, 0.0))
        print(f"| {i}-{j} | {x[2]:.2f} | {x[3]:.2f} | {x[4]:.2f} | {x[5]:.2f} | {e[0]} | {e[1]} | {100 * e[2]:.2f} | "
              f"{fin.get((x[0], x[1]), float('nan')):.2f} |")


if __name__ == "__main__":
    main()
