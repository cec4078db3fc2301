#!/usr/bin/python3
"""Tables for benchmarks/peers/run_peers.sh (called by it; reads SESSION_DIR/peers/run*/).

    summarize.py --recon build/bin/recon --runs 3 --out results/DATE.md SESSION=DIR [SESSION=DIR ...]

Per session and method, the medians over runs of: ATE RMSE and max (cm), RPE over 1 s (RMSE of the
translation, cm, and rotation, deg), time per pair (ms), total wall time (s), failures, silent gross
errors and the worst pair. All trajectories are scored by `recon eval EST REF --json` against
10_frames/reference.tum after an origin pre-alignment: the estimate is first moved rigidly so that its
first associated pose equals the reference's (EST' = G_a E_a^-1 EST). For sessions whose reference
positions are not degenerate this changes nothing (the ATE's SE(3) alignment absorbs any rigid
motion); on the straight synthetic trails (collinear positions) `recon eval` falls back to a
translation-only alignment, and without the pre-alignment every method's ATE would be the residual
of the arbitrary rotation between the two world frames (about 1.2 cm on the exact 30-frame trail
even for a method that is exact to 0.01 mm per pair).
Per pair (consecutive estimated poses versus the reference's, by timestamp): the largest rotation
of the estimated motion ("worst jump", with the reference's rotation for that pair) and the number
of pairs reported successful whose motion is off by more than 5 cm or 3 deg ("silent gross").
"""
import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile

import numpy as np

GROSS_TRANS_M = 0.05
GROSS_ROT_DEG = 3.0
METHODS = [
    ("ours", "ours (SURF + filters + SVD)"),
    ("opencv_rgbd", "OpenCV RgbdOdometry"),
    ("opencv_rgbd_cvread", "OpenCV RgbdOdometry, colour read by cv::imread"),
    ("opencv_icp", "OpenCV ICPOdometry"),
    ("opencv_rgbdicp", "OpenCV RgbdICPOdometry"),
    ("open3d_hybrid", "Open3D hybrid term"),
    ("open3d_color", "Open3D colour term"),
]


def read_tum(path):
    out = []
    with open(path) as f:
        for line in f:
            if not line.strip() or line.startswith("#"):
                continue
            v = [float(x) for x in line.split()]
            out.append((v[0], pose(v[1:4], v[4:8])))
    return out


def pose(t, q):
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = t
    return T


def quat(R):
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    return x, y, z, w


def write_tum(path, traj):
    with open(path, "w") as f:
        f.write("# timestamp tx ty tz qx qy qz qw\n")
        for t, T in traj:
            f.write("%.6f %.10f %.10f %.10f %.12f %.12f %.12f %.12f\n" % (t, *T[:3, 3], *quat(T[:3, :3])))


def nearest(ref, t, max_dt=0.02):
    best = None
    for k, (tr, _) in enumerate(ref):
        if abs(tr - t) < max_dt and (best is None or abs(tr - t) < abs(ref[best][0] - t)):
            best = k
    return best


def rot_deg(T):
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(T[:3, :3]) - 1) / 2))))


def evaluate(recon, est_path, ref_path, tmpdir, max_frames=0):
    est, ref = read_tum(est_path), read_tum(ref_path)
    if max_frames:
        est = est[:max_frames]
    a = next((i for i, (t, _) in enumerate(est) if nearest(ref, t) is not None), None)
    if a is None:
        return None
    G = ref[nearest(ref, est[a][0])][1]
    A = G @ np.linalg.inv(est[a][1])
    pre = os.path.join(tmpdir, "pre.tum")
    write_tum(pre, [(t, A @ T) for t, T in est])
    res = {}
    for tag, path in (("pre", pre), ("raw", est_path if not max_frames else pre)):
        js = os.path.join(tmpdir, tag + ".json")
        subprocess.run([recon, "eval", path, ref_path, "--json", js], check=True, stdout=subprocess.DEVNULL)
        with open(js) as f:
            res[tag] = json.load(f)
    e = res["pre"]
    out = {
        "ate_rmse_cm": 100 * e["ate"]["trans_m"]["rmse"], "ate_max_cm": 100 * e["ate"]["trans_m"]["max"],
        "rpe1s_trans_cm": 100 * e["rpe_seconds"]["trans_m"]["rmse"] if e["rpe_seconds"]["num_pairs"] else None,
        "rpe1s_rot_deg": e["rpe_seconds"]["rot_deg"]["rmse"] if e["rpe_seconds"]["num_pairs"] else None,
        "raw_alignment_status": res["raw"]["ate"]["alignment_status"],
        "raw_ate_rmse_cm": 100 * res["raw"]["ate"]["trans_m"]["rmse"],
    }
    # Per pair.
    worst = (-1.0, None, None, None)
    gross = []
    for k in range(1, len(est)):
        M = np.linalg.inv(est[k - 1][1]) @ est[k][1]
        r = rot_deg(M)
        i0, i1 = nearest(ref, est[k - 1][0]), nearest(ref, est[k][0])
        R = np.linalg.inv(ref[i0][1]) @ ref[i1][1] if i0 is not None and i1 is not None else None
        if r > worst[0]:
            worst = (r, est[k - 1][0], est[k][0], rot_deg(R) if R is not None else None)
        if R is not None:
            E = np.linalg.inv(R) @ M
            if np.linalg.norm(E[:3, 3]) > GROSS_TRANS_M or rot_deg(E) > GROSS_ROT_DEG:
                gross.append(est[k - 1][0])
    out["worst"] = worst
    out["gross_pairs"] = gross
    return out


def manifest(path):
    """timings_s.total and counts of a stage manifest (flat two-level YAML)."""
    with open(path) as f:
        text = f.read()
    def block(name):
        m = re.search(r"^%s:\n((?:  .*\n)+)" % name, text, re.M)
        return dict(re.findall(r"^  ([^:]+): (\S+)", m.group(1), re.M)) if m else {}
    return block("timings_s"), block("counts")


def frame_ids(session_dir):
    """Frame id by timestamp ("%.6f" text, as every TUM writer here prints it) of the ok frames."""
    ids = {}
    with open(os.path.join(session_dir, "10_frames", "frames.tsv")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            c = line.split("\t")
            if c[2] == "ok":
                ids["%.6f" % float(c[1])] = int(c[0])
    return ids


def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def fmt(x, nd=2):
    return "n/a" if x is None else ("%.*f" % (nd, x))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--recon", required=True)
    p.add_argument("--runs", type=int, required=True)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--o3d-max-pairs", type=int, default=0)
    p.add_argument("--command", default="")
    p.add_argument("--out", required=True)
    p.add_argument("sessions", nargs="+", help="NAME=DIR")
    a = p.parse_args()

    lines = ["# Peer odometry benchmark (frame-to-frame, same extracted frames)", ""]
    lines += [f"Command: `{a.command}`; {a.runs} runs, {a.threads} threads per method, medians over runs.",
              "ms/pair: ours = (cache_features + filter_correspondences + align_pairs manifest totals) / pairs, "
              "extraction excluded (the peers get the same extracted frames), the stages' own file reading and "
              "writing included; peers = median over pairs of (read new frame + the method's work), and without "
              "the read (\"excl. I/O\"). The OpenCV peers decode the PNG and EXR files with the pipeline's readers "
              "(the same cost per frame as ours); the cv::imread row reads the colour with OpenCV's own decoder. total wall s: the whole process (ours: the `recon run` of the three stages).",
              "ATE/RPE: `recon eval` against 10_frames/reference.tum after origin pre-alignment (see summarize.py). "
              f"silent gross: pairs reported successful whose motion is off by > {100 * GROSS_TRANS_M:.0f} cm or "
              f"> {GROSS_ROT_DEG:.0f} deg. worst jump: largest estimated rotation between consecutive frames "
              "(frame ids, reference rotation of that pair, deg).", ""]
    summary = []
    notes = []
    for spec in a.sessions:
        name, sdir = spec.split("=", 1)
        ids = frame_ids(sdir)
        ref = os.path.join(sdir, "10_frames", "reference.tum")
        rows = {}
        o3d_frames = None
        with tempfile.TemporaryDirectory() as tmp:
            for key, _ in METHODS:
                runs = []
                for r in range(1, a.runs + 1):
                    rd = os.path.join(sdir, "peers", f"run{r}")
                    traj = os.path.join(rd, key + ".tum")
                    if not os.path.exists(traj):
                        continue
                    ev = evaluate(a.recon, traj, ref, tmp)
                    if ev is None:
                        continue
                    if key == "ours":
                        tot, pairs, fails, reused = 0.0, 0, 0, 0
                        for st in ("20_features", "30_correspondences", "40_pairwise"):
                            t, c = manifest(os.path.join(rd, f"ours.{st}.manifest.yaml"))
                            tot += float(t["total"])
                            if st == "20_features":
                                reused = int(float(t.get("frames_reused", c.get("frames_reused", 0))))
                            if st == "40_pairwise":
                                pairs, fails = int(c["pairs"]), int(c["pairs_failed"])
                        with open(os.path.join(rd, "ours.wall_s")) as f:
                            wall = float(f.read())
                        if reused:
                            notes.append(f"{name} run {r}: {reused} feature files were reused (timing invalid)")
                        failed = set()
                        edges = os.path.join(rd, "ours.edges.tsv")
                        if os.path.exists(edges):
                            with open(edges) as f:
                                for line in f:
                                    c = line.split("\t")
                                    if not line.startswith("#") and len(c) > 2 and c[2] == "0":
                                        failed.add(int(c[0]))
                        m = {"ms": 1e3 * tot / max(1, pairs), "ms_noio": None, "wall": wall, "pairs": pairs,
                             "fail": fails, "failed_ids": failed}
                    else:
                        with open(os.path.join(rd, key + ".json")) as f:
                            j = json.load(f)
                        m = {"ms": j["median_ms_per_pair_with_io"], "ms_noio": j["median_ms_per_pair"],
                             "wall": j["wall_s"], "pairs": j["pairs"], "fail": j["failures"],
                             "failed_ids": set(j["failed_pair_first_ids"])}
                        if key.startswith("open3d") and j["frames"] < j["frames_listed"]:
                            o3d_frames = j["frames"]
                    m.update(ev)
                    m["silent"] = sum(1 for t in ev["gross_pairs"] if ids.get("%.6f" % t) not in m["failed_ids"])
                    runs.append(m)
                if runs:
                    rows[key] = runs
            if o3d_frames and "ours" in rows:
                cut = []
                for r in range(1, a.runs + 1):
                    traj = os.path.join(sdir, "peers", f"run{r}", "ours.tum")
                    if os.path.exists(traj):
                        ev = evaluate(a.recon, traj, ref, tmp, max_frames=o3d_frames)
                        ev.update({"ms": None, "ms_noio": None, "wall": None, "pairs": o3d_frames - 1, "fail": None,
                                   "silent": sum(1 for t in ev["gross_pairs"]
                                              if ids.get("%.6f" % t) not in rows["ours"][0]["failed_ids"])})
                        cut.append(ev)
                rows["ours_cut"] = cut
        if not rows:
            continue
        lines += [f"## {name}", "",
                  "| method | pairs | ATE RMSE cm | ATE max cm | RPE 1 s cm | RPE 1 s deg | ms/pair | ms/pair excl. I/O "
                  "| total wall s | failures | silent gross | worst jump deg (pair; ref) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        order = [k for k, _ in METHODS if not k.startswith("open3d")] + (["ours_cut"] if "ours_cut" in rows else []) + \
            [k for k, _ in METHODS if k.startswith("open3d")]
        label = dict(METHODS)
        label["ours_cut"] = f"ours, first {o3d_frames} frames (Open3D's span)" if o3d_frames else ""
        agg = {}
        for key in order:
            if key not in rows:
                continue
            rs = rows[key]
            g = {f: med([r[f] for r in rs]) for f in ("ate_rmse_cm", "ate_max_cm", "rpe1s_trans_cm", "rpe1s_rot_deg",
                                                      "ms", "ms_noio", "wall", "fail", "silent")}
            g["pairs"] = rs[0]["pairs"]
            w = rs[0]["worst"]
            agg[key] = g
            ates = [r["ate_rmse_cm"] for r in rs]
            if max(ates) - min(ates) > 0.01 * max(1e-9, max(ates)) + 1e-4:
                notes.append(f"{name} / {label[key]}: ATE differs between runs ({', '.join('%.3f' % x for x in ates)} cm)")
            if rs[0]["raw_alignment_status"] != "ok" and key == "ours":
                notes.append(f"{name}: recon eval's own ATE alignment is {rs[0]['raw_alignment_status']} "
                             f"(ours without pre-alignment: {rs[0]['raw_ate_rmse_cm']:.2f} cm)")
            pairs = f"{g['pairs']}" + (" (first)" if key.startswith("open3d") and o3d_frames else "")
            worst = "n/a" if w[1] is None else \
                f"{w[0]:.2f} ({ids.get('%.6f' % w[1], '?')}-{ids.get('%.6f' % w[2], '?')}; {fmt(w[3])})"
            lines.append(f"| {label[key]} | {pairs} | {fmt(g['ate_rmse_cm'], 3)} | {fmt(g['ate_max_cm'], 3)} | "
                         f"{fmt(g['rpe1s_trans_cm'], 3)} | {fmt(g['rpe1s_rot_deg'], 3)} | {fmt(g['ms'], 1)} | "
                         f"{fmt(g['ms_noio'], 1)} | {fmt(g['wall'], 1)} | {fmt(g['fail'], 0)} | {fmt(g['silent'], 0)} | {worst} |")
        lines.append("")
        o = agg.get("ours")
        rl = []
        if o and "opencv_rgbd" in agg:
            c = agg["opencv_rgbd"]
            rl.append(f"- time per pair, ours / OpenCV RgbdOdometry: {o['ms'] / c['ms']:.2f} "
                      f"(against its time excl. I/O: {o['ms'] / c['ms_noio']:.2f})")
        if o and "opencv_rgbd_cvread" in agg:
            rl.append(f"- time per pair, ours / OpenCV RgbdOdometry reading the colour with cv::imread: "
                      f"{o['ms'] / agg['opencv_rgbd_cvread']['ms']:.2f}")
        if o and "open3d_hybrid" in agg:
            rl.append(f"- time per pair, Open3D hybrid / ours: {agg['open3d_hybrid']['ms'] / o['ms']:.2f}")
        full_peers = {k: v for k, v in agg.items() if k.startswith("opencv") or (k.startswith("open3d") and not o3d_frames)}
        if o and full_peers:
            bk = min(full_peers, key=lambda k: full_peers[k]["ate_rmse_cm"])
            ratio = o["ate_rmse_cm"] / max(1e-9, full_peers[bk]["ate_rmse_cm"])
            rl.append(f"- ATE RMSE, ours / best peer ({label[bk]}): {ratio:.2f}")
            summary.append((name, o["ms"] / agg["opencv_rgbd"]["ms"] if "opencv_rgbd" in agg else None,
                            agg["open3d_hybrid"]["ms"] / o["ms"] if "open3d_hybrid" in agg else None, ratio, label[bk]))
        o3 = {k: v for k, v in agg.items() if k.startswith("open3d")}
        if o3d_frames and "ours_cut" in agg and o3:
            bk = min(o3, key=lambda k: o3[k]["ate_rmse_cm"])
            rl.append(f"- ATE RMSE on Open3D's span ({o3d_frames} frames), ours / {label[bk]}: "
                      f"{agg['ours_cut']['ate_rmse_cm'] / max(1e-9, o3[bk]['ate_rmse_cm']):.2f}")
        lines += rl + [""]
    if summary:
        lines += ["## Ratios over the sessions", "",
                  "| session | ms/pair ours / OpenCV RgbdOdometry | ms/pair Open3D hybrid / ours | ATE ours / best peer | best peer |",
                  "|---|---|---|---|---|"]
        for s in summary:
            lines.append(f"| {s[0]} | {fmt(s[1])} | {fmt(s[2])} | {fmt(s[3])} | {s[4]} |")
        lines.append("")
    if notes:
        lines += ["Notes:", ""] + [f"- {n}" for n in notes] + [""]
    text = "\n".join(lines)
    with open(a.out, "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
