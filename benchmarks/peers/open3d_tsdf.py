#!/usr/bin/python3
"""Peer for benchmarks/accuracy/fusion_accuracy.cc: Open3D 0.16 ScalableTSDFVolume on the same frames.

Run fusion_accuracy first (it writes <out>/<preset>/tum and metrics.json), then:
    /usr/bin/python3 benchmarks/peers/open3d_tsdf.py --out DIR --bin build/bench/fusion_accuracy \
        [--frames 60] [--presets near,middle,far]
For each preset this integrates <out>/<preset>/tum (16-bit PNG depth at 5000 units/m, groundtruth.txt
camera-to-world poses, intrinsics.txt) at the same voxel size (0.01 m), truncation (0.04 m) and depth
range (4 m) as our defaults, extracts the triangle mesh, writes its vertices as
<out>/<preset>/open3d_vertices.ply (x y z float, the layout our reader accepts), scores them with
`fusion_accuracy --score` (same truth, same metrics as our rows) and prints our rows and Open3D's.
Needs Debian's python3-open3d and python3-numpy.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

try:
    import open3d as o3d
except ImportError:
    sys.exit("open3d_tsdf.py: python3-open3d is not installed (apt-get install python3-open3d)")


def quat_to_matrix(qx, qy, qz, qw):
    n = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def read_session(tum):
    with open(os.path.join(tum, "intrinsics.txt")) as f:
        vals = [float(v) for line in f if not line.startswith("#") for v in line.split()]
    fx, fy, cx, cy, w, h = vals[:6]
    # groundtruth.txt: timestamp tx ty tz qx qy qz qw (camera-to-world, quaternion scalar last)
    poses = {}
    with open(os.path.join(tum, "groundtruth.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            t, tx, ty, tz, qx, qy, qz, qw = line.split()
            m = np.eye(4)
            m[:3, :3] = quat_to_matrix(float(qx), float(qy), float(qz), float(qw))
            m[:3, 3] = [float(tx), float(ty), float(tz)]
            poses[t] = m
    frames = []
    with open(os.path.join(tum, "associations.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            rgb_t, rgb, depth_t, depth = line.split()
            frames.append((os.path.join(tum, rgb), os.path.join(tum, depth), poses[rgb_t]))
    intr = o3d.camera.PinholeCameraIntrinsic(int(w), int(h), fx, fy, cx, cy)
    return intr, frames


def write_xyz_ply(path, pts):
    pts = np.ascontiguousarray(pts, dtype="<f4")
    header = ("ply\nformat binary_little_endian 1.0\ncomment Open3D ScalableTSDFVolume mesh vertices\n"
              "element vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n" % len(pts))
    with open(path + ".tmp", "wb") as f:
        f.write(header.encode("ascii"))
        f.write(pts.tobytes())
    os.replace(path + ".tmp", path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="/tmp/fusion_accuracy")
    ap.add_argument("--bin", default="build/bench/fusion_accuracy")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--presets", default="near,middle,far")
    ap.add_argument("--voxel", type=float, default=0.01)
    ap.add_argument("--trunc", type=float, default=0.04)
    ap.add_argument("--max-depth", type=float, default=4.0)
    a = ap.parse_args()
    rows = []
    for preset in a.presets.split(","):
        d = os.path.join(a.out, preset)
        intr, frames = read_session(os.path.join(d, "tum"))
        t0 = time.time()
        vol = o3d.pipelines.integration.ScalableTSDFVolume(
            voxel_length=a.voxel, sdf_trunc=a.trunc, color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8)
        for rgb, depth, world_from_cam in frames:
            color = o3d.io.read_image(rgb)
            dep = o3d.io.read_image(depth)
            rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
                color, dep, depth_scale=5000.0, depth_trunc=a.max_depth, convert_rgb_to_intensity=False)
            vol.integrate(rgbd, intr, np.linalg.inv(world_from_cam))  # extrinsic = cam_from_world
        mesh = vol.extract_triangle_mesh()
        seconds = time.time() - t0
        ply = os.path.join(d, "open3d_vertices.ply")
        write_xyz_ply(ply, np.asarray(mesh.vertices))
        res = subprocess.run([a.bin, "--score", ply, "--preset", preset, "--frames", str(a.frames), "--method", "open3d"],
                             capture_output=True, text=True, check=True)
        row = res.stdout.strip().splitlines()[-1] + "   (integration+mesh %.2f s)" % seconds
        ours = []
        mj = os.path.join(d, "metrics.json")
        if os.path.exists(mj):
            with open(mj) as f:
                ours = json.load(f)
        rows.append((preset, ours, row, res.stdout.strip().splitlines()[0]))
    header = rows[0][3] if rows else ""
    print(header)
    for preset, ours, row, _ in rows:
        for m in ours:
            print("%-7s %-8s %9d %9.2f %9.2f %9.2f %9.2f %8.3f %9.2f %8.2f" % (
                preset, m["method"], m["points"], m["acc_mean_mm"], m["acc_median_mm"], m["acc_p95_mm"],
                m["comp_mean_mm"], m["comp_within_1cm"], m["chamfer_mm"], m["seconds"]))
        print(row)


if __name__ == "__main__":
    main()
