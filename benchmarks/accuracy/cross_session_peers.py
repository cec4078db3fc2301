#!/usr/bin/python3
"""Peer columns of the cross-session table (called by cross_session.sh after its runs).

    cross_session_peers.py --recon BUILD/bin/recon --peer BUILD/bench/opencv_rgbd_odometry \
        [--open3d] [--threads 2] [--reuse] WORKSPACE

For every session folder of WORKSPACE (the cross-session job's, after align_pairs), on the same
extracted frames (10_frames): OpenCV 4.6 cv::rgbd::RgbdOdometry (benchmarks/peers/
opencv_rgbd_odometry.cc, library defaults) and, with --open3d, Open3D 0.16's hybrid-term odometry
(benchmarks/peers/open3d_odometry.py, all pairs), beside our odometry (40_pairwise/trajectory.tum).
Per method: ATE RMSE (cm) and per-frame rotation RPE (RMSE, deg) by `recon eval` against
10_frames/reference.tum, the pairs the method reported failed, and the worst pair: the consecutive
pair whose estimated motion is farthest from the reference's (translation cm / rotation deg, the
frame ids). The peers do not flag gross errors, so the worst pair shows what they pass silently.
Peer outputs go to WORKSPACE/SESSION/peers/ (outside the repository); --reuse scores a peer's
trajectory and summary already there instead of running the peer again.
"""
import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "peers"))
from summarize import frame_ids, nearest, read_tum, rot_deg  # noqa: E402


def evaluate(recon, traj, ref, out_json):
    subprocess.run([recon, "eval", traj, ref, "--json", out_json], check=True, stdout=subprocess.DEVNULL)
    with open(out_json) as f:
        e = json.load(f)
    rf = e.get("rpe_frames", {})
    est, rr = read_tum(traj), read_tum(ref)
    worst = None
    for k in range(1, len(est)):
        i0, i1 = nearest(rr, est[k - 1][0]), nearest(rr, est[k][0])
        if i0 is None or i1 is None:
            continue
        E = np.linalg.inv(np.linalg.inv(rr[i0][1]) @ rr[i1][1]) @ (np.linalg.inv(est[k - 1][1]) @ est[k][1])
        err = (100 * float(np.linalg.norm(E[:3, 3])), rot_deg(E), est[k - 1][0], est[k][0])
        # Worst by the larger of (translation / 1 cm, rotation / 1 deg): either can be the gross one.
        if worst is None or max(err[0], err[1]) > max(worst[0], worst[1]):
            worst = err
    return {"ate_cm": 100 * e["ate"]["trans_m"]["rmse"],
            "rot_deg": rf.get("rot_deg", {}).get("rmse") if rf.get("num_pairs", 0) else None, "worst": worst}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--recon", required=True)
    p.add_argument("--peer", required=True)
    p.add_argument("--open3d", action="store_true")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--reuse", action="store_true", help="score peer outputs already in SESSION/peers/")
    p.add_argument("workspace")
    a = p.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    if a.open3d and subprocess.run(["/usr/bin/python3", "-c", "import open3d"], capture_output=True).returncode:
        print("cross_session_peers.py: python3-open3d missing: Open3D rows skipped", file=sys.stderr)
        a.open3d = False
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    print("| session | method | odometry ATE cm | RPE rot/frame deg | failed pairs | worst pair cm / deg (frames) |")
    print("|---|---|---|---|---|---|")
    for name in sorted(os.listdir(a.workspace)):
        sdir = os.path.join(a.workspace, name)
        frames = os.path.join(sdir, "10_frames")
        ref = os.path.join(frames, "reference.tum")
        ours = os.path.join(sdir, "40_pairwise", "trajectory.tum")
        if not (os.path.exists(ref) and os.path.exists(ours)):
            continue
        ids = frame_ids(sdir)
        pd = os.path.join(sdir, "peers")
        os.makedirs(pd, exist_ok=True)
        rows = [("ours (align_pairs)", ours, None)]
        have = lambda *f: a.reuse and all(os.path.exists(x) for x in f)
        cv_tum, cv_json = os.path.join(pd, "opencv_rgbd.tum"), os.path.join(pd, "opencv_rgbd.json")
        if not have(cv_tum, cv_json):
            subprocess.run([a.peer, "--frames", frames, "--method", "rgbd", "--threads", str(a.threads), "--out", cv_tum,
                            "--json", cv_json], check=True, stdout=subprocess.DEVNULL, env=env)
        rows.append(("OpenCV RgbdOdometry", cv_tum, cv_json))
        o3_tum, o3_json = os.path.join(pd, "open3d_hybrid.tum"), os.path.join(pd, "open3d_hybrid.json")
        if a.open3d and have(o3_tum, o3_json):
            rows.append(("Open3D hybrid odometry", o3_tum, o3_json))
        elif a.open3d:
            npy = os.path.join(pd, "depth_npy")
            os.makedirs(npy, exist_ok=True)
            subprocess.run([a.peer, "--frames", frames, "--export-depth-npy", npy], check=True,
                           stdout=subprocess.DEVNULL)
            subprocess.run(["/usr/bin/python3", os.path.join(here, "..", "peers", "open3d_odometry.py"), "--frames",
                            frames, "--depth-npy", npy, "--jacobian", "hybrid", "--threads", str(a.threads),
                            "--max-pairs", "0", "--out", o3_tum, "--json", o3_json], check=True,
                           stdout=subprocess.DEVNULL, env=env)
            subprocess.run(["rm", "-rf", npy], check=True)
            rows.append(("Open3D hybrid odometry", o3_tum, o3_json))
        for label, traj, js in rows:
            r = evaluate(a.recon, traj, ref, os.path.join(pd, "eval.json"))
            if js:
                with open(js) as f:
                    failed = str(json.load(f)["failures"])
            else:
                edges = os.path.join(sdir, "40_pairwise", "edges.tsv")
                with open(edges) as f:
                    failed = str(sum(1 for l in f if not l.startswith("#") and l.split("\t")[2] == "0"))
            w = r["worst"]
            ws = "-" if w is None else (f"{w[0]:.2f} / {w[1]:.2f} ({ids.get('%.6f' % w[2], '?')}-"
                                        f"{ids.get('%.6f' % w[3], '?')})")
            rot = "-" if r["rot_deg"] is None else f"{r['rot_deg']:.2f}"
            print(f"| {name} | {label} | {r['ate_cm']:.2f} | {rot} | {failed} | {ws} |", flush=True)


if __name__ == "__main__":
    main()
