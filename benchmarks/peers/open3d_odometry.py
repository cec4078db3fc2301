#!/usr/bin/python3
"""Peer benchmark: Open3D 0.16 frame-to-frame RGB-D odometry on an extracted session (10_frames/).

    /usr/bin/python3 benchmarks/peers/open3d_odometry.py --frames WS/SESSION/10_frames \
        --depth-npy DIR --jacobian hybrid|color --out TRAJ.tum [--json STATS.json] \
        [--threads 2] [--max-pairs 0] [--fallback constant_velocity|identity]

Same inputs as the OpenCV peer: frames.tsv (status "ok" frames), intrinsics.yaml, the colour PNGs.
Depth: DIR/NNNNNN.npy (float32 metres, 0 = invalid), written from the depth EXRs by
`opencv_rgbd_odometry --frames F --export-depth-npy DIR` - Open3D does not read EXR (and python's
cv2 returned all zeros for the single-channel "Z" files of older versions; the "Y" files of
pipeline/io/exr_depth.h it reads). The .npy files hold the EXR values bit for bit.

o3d.pipelines.odometry.compute_rgbd_odometry(source = frame i-1, target = frame i) with
RGBDOdometryJacobianFromHybridTerm (Park et al. 2017) or FromColorTerm (Steinbruecker et al.
2011), library defaults (OdometryOption: iterations [20, 10, 5], depth_diff_max 0.03 m, depth range
0-4 m); RGBD images from create_from_color_and_depth(depth_scale 1, no extra truncation,
convert_rgb_to_intensity). The returned matrix maps source points into the target camera
(p_target = T p_source, i.e. cam_i_from_cam_{i-1}; verified on the exact synthetic session), so
world_from_cam_i = world_from_cam_{i-1} T^-1 with world = the first frame's camera. A pair fails
when is_success is False; the chain then uses the previous motion (constant velocity, like our
align_pairs default) or identity. Open3D's API takes both images per call, so each pair rebuilds
both pyramids (there is no frame cache to reuse); the per-pair time covers that call only, and the
"with I/O" time adds reading the new frame.
Threads: OMP_NUM_THREADS is set to --threads before Open3D is imported.
Output: TUM trajectory (camera-to-world) and a JSON summary in the same keys as the OpenCV peer.
"""
import argparse
import json
import math
import os
import sys
import time


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--frames", required=True, help="10_frames folder")
    p.add_argument("--depth-npy", required=True, help="folder of NNNNNN.npy depth (metres)")
    p.add_argument("--jacobian", choices=["hybrid", "color"], required=True)
    p.add_argument("--out", required=True, help="TUM trajectory to write")
    p.add_argument("--json", default="", help="summary JSON to write")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--max-pairs", type=int, default=0, help="stop after this many pairs (0 = all)")
    p.add_argument("--fallback", choices=["constant_velocity", "identity"], default="constant_velocity")
    return p.parse_args()


args = parse_args()
os.environ["OMP_NUM_THREADS"] = str(args.threads)
import numpy as np  # noqa: E402

try:
    import open3d as o3d  # noqa: E402
except ImportError:
    sys.exit("open3d_odometry.py: python3-open3d is not installed (apt-get install python3-open3d)")


def read_frames(d):
    rows = []
    with open(os.path.join(d, "frames.tsv")) as f:
        for line in f:
            if not line.strip() or line.startswith("#"):
                continue
            c = line.rstrip("\n").split("\t")
            if len(c) < 5:
                sys.exit(f"{d}/frames.tsv: bad line {line!r}")
            if c[2] != "ok":
                continue
            rows.append((int(c[0]), float(c[1]), c[3], c[4]))
    if not rows:
        sys.exit(f"{d}/frames.tsv: no frame with status ok")
    return rows


def read_intrinsics(d):
    kv = {}
    with open(os.path.join(d, "intrinsics.yaml")) as f:
        for line in f:
            if line.startswith("#") or ":" not in line:
                continue
            k, v = line.split(":", 1)
            kv[k.strip()] = v.strip()
    dist = [float(x) for x in kv.get("distortion", "[0]").strip("[]").split(",") if x.strip()]
    if any(x != 0 for x in dist):
        sys.exit(f"{d}/intrinsics.yaml: distortion is not zero")
    return (int(kv["width"]), int(kv["height"]), float(kv["fx"]), float(kv["fy"]), float(kv["cx"]), float(kv["cy"]))


def rotation_deg(T):
    c = max(-1.0, min(1.0, (np.trace(T[:3, :3]) - 1.0) / 2.0))
    return math.degrees(math.acos(c))


def quaternion_xyzw(R):
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    tr = np.trace(R)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    return x, y, z, w


def main():
    t_start = time.perf_counter()
    rows = read_frames(args.frames)
    w, h, fx, fy, cx, cy = read_intrinsics(args.frames)
    intr = o3d.camera.PinholeCameraIntrinsic(w, h, fx, fy, cx, cy)
    option = o3d.pipelines.odometry.OdometryOption()
    jac = (o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm() if args.jacobian == "hybrid"
           else o3d.pipelines.odometry.RGBDOdometryJacobianFromColorTerm())

    def load(row):
        fid, _, color_file, _ = row
        color = o3d.io.read_image(os.path.join(args.frames, color_file))
        depth = np.load(os.path.join(args.depth_npy, f"{fid:06d}.npy"))
        if np.asarray(color).shape[:2] != depth.shape or depth.shape != (h, w):
            sys.exit(f"frame {fid}: colour/depth/intrinsics sizes differ")
        return o3d.geometry.RGBDImage.create_from_color_and_depth(
            color, o3d.geometry.Image(np.ascontiguousarray(depth, dtype=np.float32)),
            depth_scale=1.0, depth_trunc=1e6, convert_rgb_to_intensity=True)

    n = len(rows) if args.max_pairs <= 0 else min(len(rows), args.max_pairs + 1)
    t0 = time.perf_counter()
    prev = load(rows[0])
    io_s = time.perf_counter() - t0
    compute_s = 0.0
    poses = [np.eye(4)]
    ms, ms_io, failed = [], [], []
    last = np.eye(4)
    worst = (-1.0, 0.0, -1, -1)
    for i in range(1, n):
        t0 = time.perf_counter()
        cur = load(rows[i])
        t1 = time.perf_counter()
        ok, T, _info = o3d.pipelines.odometry.compute_rgbd_odometry(prev, cur, intr, np.eye(4), jac, option)
        t2 = time.perf_counter()
        io_s += t1 - t0
        compute_s += t2 - t1
        ms.append((t2 - t1) * 1e3)
        ms_io.append((t2 - t0) * 1e3)
        T = np.asarray(T)
        if ok and np.all(np.isfinite(T)):
            motion = T
            last = T
        else:
            failed.append(rows[i - 1][0])
            motion = np.eye(4) if args.fallback == "identity" else last
        rot = rotation_deg(motion)
        if rot > worst[0]:
            worst = (rot, float(np.linalg.norm(motion[:3, 3])), rows[i - 1][0], rows[i][0])
        poses.append(poses[-1] @ np.linalg.inv(motion))
        prev = cur

    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        f.write(f"# Open3D {o3d.__version__} compute_rgbd_odometry {args.jacobian} term, frame-to-frame; "
                "camera-to-world, world = first frame's camera\n# timestamp tx ty tz qx qy qz qw\n")
        for k in range(n):
            P = poses[k]
            q = quaternion_xyzw(P[:3, :3])
            f.write("%.6f %.10f %.10f %.10f %.12f %.12f %.12f %.12f\n" % (rows[k][1], P[0, 3], P[1, 3], P[2, 3], *q))
    os.replace(tmp, args.out)
    wall_s = time.perf_counter() - t_start
    summary = {
        "peer": f"open3d_{args.jacobian}", "open3d_version": o3d.__version__, "frames": n, "frames_listed": len(rows),
        "pairs": n - 1, "failures": len(failed), "failed_pair_first_ids": failed[:50],
        "median_ms_per_pair": float(np.median(ms)) if ms else 0.0, "mean_ms_per_pair": float(np.mean(ms)) if ms else 0.0,
        "median_ms_per_pair_with_io": float(np.median(ms_io)) if ms_io else 0.0,
        "compute_s": compute_s, "io_s": io_s, "wall_s": wall_s, "threads": args.threads,
        "max_depth_m": option.depth_max, "fallback": args.fallback,
        "worst_pair": {"id0": worst[2], "id1": worst[3], "rotation_deg": worst[0], "translation_m": worst[1]},
    }
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f)
            f.write("\n")
    print("open3d_%s: %d pairs, %d failures, median %.1f ms/pair (%.1f with I/O), wall %.2f s"
          % (args.jacobian, n - 1, len(failed), summary["median_ms_per_pair"], summary["median_ms_per_pair_with_io"], wall_s))


main()
