#!/usr/bin/python3
"""Scaling benchmark (issue 23): synthetic "walk" sessions of growing length through every stage.

Each stage runs as its own process (build/bin/recon-<stage>, forced) under /usr/bin/time, so every
row has its own wall time, CPU time (user + sys) and peak RSS. Counts (loop candidates, edges,
landmarks) come from the stage manifests. Writes a Markdown table and a PNG of CPU time per frame
against frames (log x).

  /usr/bin/python3 benchmarks/scale/run_scale.py --build build --frames 1000 5000 [--threads 2]
      [--out benchmarks/runtime/results/scale] [--workspace build/bench-scale] [--stages refine_bundle fuse_map]

--stages reruns only the named stages on a workspace whose earlier stages are already there (e.g. a
refine_bundle change measured on the same upstream artifacts); each row is also kept in
<workspace>/walk_<N>.<stage>.json, and the table and plot are made of every row found there.
"""
import argparse
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import yaml

COUNT_KEYS = {
    "extract_frames": ["frames"],
    "cache_features": [],
    "filter_correspondences": ["pairs"],
    "align_pairs": ["edges_ok", "edges"],
    "refine_bundle": ["keyframes", "loop_candidates", "loops_accepted", "odometry_edges", "window_edges",
                      "ba_landmarks", "ba_observations", "loop_index_clusters", "loop_index_scored",
                      "loop_index_exhaustive", "loop_index_budget_limited"],
    "fuse_map": ["voxels", "points"],
}

TIMING_KEYS = {
    "refine_bundle": ["loop_vocabulary", "loop_describe", "loop_index", "loop_ranking", "loop_verification",
                      "loop_detection", "pose_graph", "bundle_adjustment"],
}


def stages(build):
    out = subprocess.run([os.path.join(build, "bin", "recon"), "stages"], check=True, capture_output=True,
                         text=True).stdout
    rows = []
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 3 and f[2].startswith("recon-"):
            rows.append((f[0], f[1].rstrip("/"), f[2]))
    return rows


def write_job(path, workspace, frames, threads, depth_cache_mb=None):
    job = {
        "schema_version": 1,
        "job": {"name": "scale", "workspace": workspace, "threads": threads, "seed": 42},
        "sessions": [{
            "name": f"walk_{frames}",
            "source": "synthetic",
            "synthetic": {"preset": "middle", "trajectory": "walk", "num_frames": frames, "noise": {"enabled": True}},
        }],
    }
    if depth_cache_mb is not None:  # job.depth_cache_mb: decoded depth kept in memory (default 1024 MB)
        job["job"]["depth_cache_mb"] = depth_cache_mb
    with open(path, "w") as f:
        yaml.safe_dump(job, f, sort_keys=False)


def run_stage(build, exe, job, session, threads):
    cmd = ["/usr/bin/time", "-f", "TIME %e %U %S %M", os.path.join(build, "bin", exe), "--job", job, "--session",
           session, "--force", "--threads", str(threads), "--quiet"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.stderr.write(p.stdout + p.stderr)
        raise SystemExit(f"{exe} failed ({p.returncode})")
    line = [l for l in p.stderr.splitlines() if l.startswith("TIME ")][-1].split()
    return {"wall_s": float(line[1]), "cpu_s": float(line[2]) + float(line[3]), "rss_mb": int(line[4]) / 1024.0}


def counts(stage_dir, stage):
    path = os.path.join(stage_dir, "manifest.yaml")
    if not os.path.exists(path):
        return {}
    m = yaml.safe_load(open(path)) or {}
    c = m.get("counts", {}) or {}
    out = {k: c[k] for k in COUNT_KEYS.get(stage, []) if k in c}
    t = m.get("timings_s", {}) or {}  # the stage's own wall-time split
    out.update({f"{k} s": round(t[k], 2) for k in TIMING_KEYS.get(stage, []) if k in t})
    return out


def plot(results, stage_names, path):
    """CPU seconds per frame against frames, one line per stage (log-log axes)."""
    w, h, m = 900, 560, 70
    img = np.full((h, w, 3), 255, np.uint8)
    ns = sorted(results)
    vals = [results[n][s]["cpu_s"] / n for n in ns for s in stage_names if results[n][s]["cpu_s"] > 0]
    lo, hi = np.log10(min(vals)) - 0.2, np.log10(max(vals)) + 0.2
    xlo, xhi = np.log10(min(ns)) - 0.1, np.log10(max(ns)) + 0.1
    X = lambda n: int(m + (np.log10(n) - xlo) / (xhi - xlo) * (w - 2 * m - 160))
    Y = lambda v: int(h - m - (np.log10(v) - lo) / (hi - lo) * (h - 2 * m))
    cv2.rectangle(img, (m, m), (w - m - 160, h - m), (0, 0, 0), 1)
    for n in ns:
        cv2.putText(img, str(n), (X(n) - 15, h - m + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    for e in range(int(np.floor(lo)), int(np.ceil(hi)) + 1):
        for mult in (1, 2, 5):
            v = mult * 10.0 ** e
            if lo <= np.log10(v) <= hi:
                cv2.line(img, (m, Y(v)), (w - m - 160, Y(v)), (225, 225, 225), 1)
                cv2.putText(img, f"{v:g}", (5, Y(v) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    colours = [(200, 0, 0), (0, 150, 0), (0, 0, 200), (200, 0, 200), (0, 150, 200), (100, 100, 0), (0, 0, 0)]
    for k, s in enumerate(stage_names):
        c = colours[k % len(colours)]
        pts = [(X(n), Y(results[n][s]["cpu_s"] / n)) for n in ns if results[n][s]["cpu_s"] > 0]
        for a, b in zip(pts, pts[1:]):
            cv2.line(img, a, b, c, 2)
        for p in pts:
            cv2.circle(img, p, 4, c, -1)
        cv2.putText(img, s, (w - m - 150, m + 20 + 20 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45, c, 1)
    cv2.putText(img, "CPU s per frame (user+sys) vs frames, synthetic walk", (m, m - 20), cv2.FONT_HERSHEY_SIMPLEX,
                0.55, (0, 0, 0), 1)
    cv2.imwrite(path, img)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--frames", type=int, nargs="+", default=[1000, 5000])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--workspace", default="build/bench-scale")
    ap.add_argument("--out", default="build/bench-scale/scale")
    ap.add_argument("--stages", nargs="+", default=None, help="run only these stages (default: all)")
    ap.add_argument("--depth-cache-mb", type=int, default=None,
                    help="job.depth_cache_mb (default: the job's, 1024): peak RSS includes what the cache holds")
    a = ap.parse_args()
    build = os.path.abspath(a.build)
    ws = os.path.abspath(a.workspace)
    os.makedirs(ws, exist_ok=True)
    rows = stages(build)
    results, extra = {}, {}
    for n in a.frames:
        job = os.path.join(ws, f"walk_{n}.yaml")
        write_job(job, ws, n, a.threads, a.depth_cache_mb)
        session = f"walk_{n}"
        results[n], extra[n] = {}, {}
        for name, folder, exe in rows:
            row_file = os.path.join(ws, f"{session}.{name}.json")
            if a.stages and name not in a.stages:
                if os.path.exists(row_file):
                    results[n][name] = json.load(open(row_file))
                continue
            r = run_stage(build, exe, job, session, a.threads)
            r["counts"] = counts(os.path.join(ws, session, folder), name)
            results[n][name] = r
            json.dump(r, open(row_file, "w"))
            print(f"{n} frames {name}: wall {r['wall_s']:.1f} s, cpu {r['cpu_s']:.1f} s, "
                  f"{1000 * r['cpu_s'] / n:.2f} cpu ms/frame, peak {r['rss_mb']:.0f} MB {r['counts']}", flush=True)
    names = [r[0] for r in rows if all(r[0] in results[n] for n in results)]
    lines = ["| frames | stage | wall s | CPU s | CPU ms/frame | peak RSS MB | counts |", "|---|---|---|---|---|---|---|"]
    for n in sorted(results):
        for s in names:
            r = results[n][s]
            cs = ", ".join(f"{k} {v}" for k, v in r["counts"].items())
            lines.append(f"| {n} | {s} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {1000 * r['cpu_s'] / n:.2f} | "
                         f"{r['rss_mb']:.0f} | {cs} |")
    table = "\n".join(lines) + "\n"
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    open(a.out + ".md", "w").write(table)
    plot(results, names, a.out + ".png")
    print(table)
    print(f"wrote {a.out}.md and {a.out}.png")


if __name__ == "__main__":
    main()
