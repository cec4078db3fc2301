#!/usr/bin/python3
"""Peer: Open3D 0.16's whole reconstruction system (examples/reconstruction_system) on a TUM-layout set.

    /usr/bin/python3 benchmarks/peers/open3d_reconstruction.py \
        [--dataset /work/shared/data/tum_fr1_rpy_450_649] [--camera fr1|fr2|fr3|FX,FY,CX,CY] \
        [--out /work/scratch/o3d_recon/<dataset name>] [--recon build/bin/recon] [--threads 2] \
        [--multi-threading auto|on|off] [--depth-max 3.0] [--frames-per-fragment 100]

What it does (every output goes under --out, outside the repository):
1. Input. Reads DATASET/associations.txt (rgb_ts rgb depth_ts depth) and builds Open3D's layout in
   OUT/input/: color/NNNNNN.<png|jpg> and depth/NNNNNN.png as symlinks in association order (the
   system lists both folders and pairs them by sorted name), intrinsic.json (PinholeCameraIntrinsic,
   640x480, the camera's fx fy cx cy) and config.json. Open3D gets the RAW images and a PINHOLE
   intrinsic: freiburg1 colour is distorted (k1 0.26, k2 -0.95, ...) and is not undistorted here, which
   is how the system is normally run on TUM (freiburg3 images are already undistorted).
   Config choices (Open3D 0.16 ships no TUM config: config/tutorial.json and initialize_config.py's
   defaults are the reference, and every value not listed is left to initialize_config's default):
     depth_scale 5000            TUM 16-bit depth PNG, value / 5000 = m
     depth_max 3.0, depth_min 0.3  the tutorial's / initialize_config's defaults
     voxel_size 0.05             tutorial default (fragment registration / refinement / FPFH)
     tsdf_cubic_size 3.0         tutorial default (TSDF voxel = 3.0 / 512 = 5.9 mm)
     depth_diff_max 0.07         tutorial default (RGB-D odometry)
     n_frames_per_fragment 100, n_keyframes_per_n_frame 5   initialize_config defaults
     preference_loop_closure_odometry 0.1 / _registration 5.0, icp_method color,
     global_registration ransac  tutorial defaults
     python_multi_threading      on when the machine has more than one core (joblib, one process per
                                 fragment in make_fragments, per pair in register/refine)
2. System. Copies examples/reconstruction_system and examples/open3d_example.py from the installed
   python3-open3d to OUT/system/ and patches the COPY (the installed package is never touched):
   opencv_pose_estimation.py assigns a (3, 1) array's rows into a length-3 slice, which NumPy >= 1.24
   rejects ("setting an array element with a sequence"), so make_fragments crashes at the first
   keyframe pair; isl-org/Open3D issue 6119, fixed upstream by a one-line change (PR 6120): the copy
   gets `Transform_good[:3, 3] = t_approx.ravel()`. Then runs run_system.py --make, --register,
   --refine, --integrate, one process per step (timed separately; log in OUT/logs/<step>.log) with
   OMP_NUM_THREADS=--threads and OMP_WAIT_POLICY=PASSIVE (as run_peers.sh).
3. Trajectory. The integrate step writes scene/trajectory.log (camera-to-world per frame = refined
   scene pose of the fragment x optimized fragment pose of the frame); it is written as OUT/open3d.tum
   with the frames' colour time stamps (world = the first frame's camera).
4. Evaluation with our evaluator: `recon eval OUT/open3d.tum DATASET/groundtruth.txt --json ...`:
   ATE RMSE, RPE over 1 s, and the RPE over 1 frame whose worst pair is the "worst jump" (largest
   translation and largest rotation error between consecutive frames).
   Diagnostics from the pose graphs: per fragment the odometry edges that are exactly identity (the
   system keeps a failed odometry as identity without saying so), the keyframe loop edges before / after
   pruning by the global optimisation, and the scene's fragment-to-fragment edges before / after pruning.
5. Prints one summary line and writes OUT/open3d.tum, OUT/summary.json, OUT/eval.json, OUT/logs/.
Needs Debian's python3-open3d, python3-opencv, python3-joblib (scripts/install-deps --peers).
"""
import argparse
import json
import math
import multiprocessing
import os
import shutil
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
CAMERAS = {  # TUM RGB-D colour cameras (fx, fy, cx, cy); see the datasets' READMEs
    "fr1": (517.3, 516.5, 318.6, 255.3),
    "fr2": (520.9, 521.0, 325.1, 249.7),
    "fr3": (535.4, 539.2, 320.1, 247.6),
}
PATCH_FILE = "opencv_pose_estimation.py"
PATCH_OLD = "Transform_good[:3, 3] = [t_approx[0], t_approx[1], t_approx[2]]"
PATCH_NEW = "Transform_good[:3, 3] = t_approx.ravel()  # isl-org/Open3D#6119 (NumPy >= 1.24)"
STEPS = ["make", "register", "refine", "integrate"]
TEMPLATES = {  # initialize_config.py's defaults (the config written here does not set them)
    "template_fragment_posegraph": "fragments/fragment_%03d.json",
    "template_fragment_posegraph_optimized": "fragments/fragment_optimized_%03d.json",
    "template_global_posegraph": "scene/global_registration.json",
    "template_global_posegraph_optimized": "scene/global_registration_optimized.json",
    "template_refined_posegraph": "scene/refined_registration.json",
    "template_refined_posegraph_optimized": "scene/refined_registration_optimized.json",
    "template_global_traj": "scene/trajectory.log",
}


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--dataset", default="/work/shared/data/tum_fr1_rpy_450_649")
    p.add_argument("--camera", default="auto", help="fr1|fr2|fr3|FX,FY,CX,CY (auto: from the folder name)")
    p.add_argument("--out", default="", help="results folder (default /work/scratch/o3d_recon/<dataset name>)")
    p.add_argument("--recon", default=os.path.join(ROOT, "build", "bin", "recon"))
    p.add_argument("--threads", type=int, default=2, help="OMP_NUM_THREADS of every step")
    p.add_argument("--multi-threading", choices=["auto", "on", "off"], default="auto",
                   help="config python_multi_threading (auto: on when cpu_count > 1)")
    p.add_argument("--depth-max", type=float, default=3.0)
    p.add_argument("--frames-per-fragment", type=int, default=100)
    p.add_argument("--o3d-examples", default="", help="installed examples folder (default: from open3d.__file__)")
    p.add_argument("--eval-only", action="store_true",
                   help="do not run the system again: re-evaluate OUT/open3d.tum (steps' times from OUT/summary.json)")
    return p.parse_args()


def read_associations(dataset):
    rows = []
    with open(os.path.join(dataset, "associations.txt")) as f:
        for line in f:
            if not line.strip() or line.startswith("#"):
                continue
            t_rgb, rgb, t_depth, depth = line.split()[:4]
            rows.append((t_rgb, os.path.join(dataset, rgb), t_depth, os.path.join(dataset, depth)))
    if not rows:
        sys.exit(f"{dataset}/associations.txt: no frames")
    return rows


def camera(spec, dataset):
    if spec == "auto":
        name = os.path.basename(os.path.normpath(dataset)).lower()
        for key in CAMERAS:
            if key in name:
                return key, CAMERAS[key]
        sys.exit(f"--camera: cannot tell the TUM camera from {name!r}; pass fr1|fr2|fr3|FX,FY,CX,CY")
    if spec in CAMERAS:
        return spec, CAMERAS[spec]
    v = [float(x) for x in spec.split(",")]
    if len(v) != 4:
        sys.exit("--camera: FX,FY,CX,CY")
    return "custom", tuple(v)


def build_input(rows, inp, intr, a, multi):
    for sub in ("color", "depth"):
        os.makedirs(os.path.join(inp, sub))
    for i, (_, rgb, _, depth) in enumerate(rows):
        os.symlink(rgb, os.path.join(inp, "color", "%06d%s" % (i, os.path.splitext(rgb)[1].lower())))
        os.symlink(depth, os.path.join(inp, "depth", "%06d.png" % i))
    fx, fy, cx, cy = intr
    with open(os.path.join(inp, "intrinsic.json"), "w") as f:  # PinholeCameraIntrinsic, column-major K
        json.dump({"width": 640, "height": 480, "intrinsic_matrix": [fx, 0, 0, 0, fy, 0, cx, cy, 1]}, f, indent=1)
    config = {
        "name": "rgbd-recon peer run on " + a.dataset,
        "path_dataset": inp + "/",
        "path_intrinsic": os.path.join(inp, "intrinsic.json"),
        "depth_scale": 5000.0,
        "depth_min": 0.3,
        "depth_max": a.depth_max,
        "voxel_size": 0.05,
        "depth_diff_max": 0.07,
        "preference_loop_closure_odometry": 0.1,
        "preference_loop_closure_registration": 5.0,
        "tsdf_cubic_size": 3.0,
        "icp_method": "color",
        "global_registration": "ransac",
        "python_multi_threading": multi,
        "n_frames_per_fragment": a.frames_per_fragment,
        "n_keyframes_per_n_frame": 5,
    }
    path = os.path.join(inp, "config.json")
    with open(path, "w") as f:
        json.dump(config, f, indent=1)
    return path, config


def copy_system(examples, dst):
    os.makedirs(dst)
    shutil.copytree(os.path.join(examples, "reconstruction_system"), os.path.join(dst, "reconstruction_system"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(os.path.join(examples, "open3d_example.py"), dst)
    # isl-org/Open3D issue 6119 (fix: PR 6120): under NumPy >= 1.24 the assignment of t_approx's (3, 1)
    # rows raises ValueError at the first keyframe pair of make_fragments. Patch the copy only.
    f = os.path.join(dst, "reconstruction_system", PATCH_FILE)
    with open(f) as fh:
        src = fh.read()
    n = src.count(PATCH_OLD)
    if n != 1:
        sys.exit(f"{f}: expected the line {PATCH_OLD!r} once, found {n} times (another Open3D version?)")
    with open(f, "w") as fh:
        fh.write(src.replace(PATCH_OLD, PATCH_NEW))
    return os.path.join(dst, "reconstruction_system")


def read_log(path):
    """Open3D .log trajectory: per pose a 'i j k' line and 4 matrix rows."""
    import numpy as np
    with open(path) as f:
        lines = [ln for ln in f if ln.strip()]
    poses = []
    for k in range(0, len(lines), 5):
        poses.append(np.array([[float(x) for x in lines[k + r].split()] for r in range(1, 5)]))
    return poses


def quat(R):
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    return x, y, z, w


def graph_stats(o3d, inp, config, n_fragments):
    """Edge counts of the fragment and scene pose graphs (before and after the global optimisation)."""
    import numpy as np
    out = {"fragments": []}
    for fid in range(n_fragments):
        d = {"fragment": fid}
        for tag, tmpl in (("raw", "template_fragment_posegraph"), ("optimized", "template_fragment_posegraph_optimized")):
            p = os.path.join(inp, config[tmpl] % fid)
            if not os.path.exists(p):
                continue
            g = o3d.io.read_pose_graph(p)
            odo = [e for e in g.edges if not e.uncertain]
            loops = [e for e in g.edges if e.uncertain]
            d[tag] = {"nodes": len(g.nodes), "odometry_edges": len(odo), "loop_edges": len(loops)}
            if tag == "raw":
                d["odometry_identity"] = sum(1 for e in odo if np.array_equal(np.asarray(e.transformation), np.eye(4)))
        out["fragments"].append(d)
    for tag, tmpl in (("global_raw", "template_global_posegraph"), ("global_optimized", "template_global_posegraph_optimized"),
                      ("refined_raw", "template_refined_posegraph"),
                      ("refined_optimized", "template_refined_posegraph_optimized")):
        p = os.path.join(inp, config[tmpl])
        if os.path.exists(p):
            g = o3d.io.read_pose_graph(p)
            out[tag] = {"nodes": len(g.nodes), "odometry_edges": sum(1 for e in g.edges if not e.uncertain),
                        "loop_edges": sum(1 for e in g.edges if e.uncertain),
                        "loop_pairs": sorted([int(e.source_node_id), int(e.target_node_id)] for e in g.edges if e.uncertain)}
    return out


def main():
    a = parse_args()
    a.dataset = os.path.abspath(a.dataset)
    name = os.path.basename(os.path.normpath(a.dataset))
    out = os.path.abspath(a.out or os.path.join("/work/scratch/o3d_recon", name))
    cam, intr = camera(a.camera, a.dataset)
    multi = {"on": True, "off": False}.get(a.multi_threading, multiprocessing.cpu_count() > 1)
    if not os.access(a.recon, os.X_OK):
        sys.exit(f"open3d_reconstruction.py: {a.recon} not found (build the project: make build)")
    import numpy as np  # noqa: F401
    try:
        import open3d as o3d
    except ImportError:
        sys.exit("open3d_reconstruction.py: python3-open3d is missing (scripts/install-deps --peers; run with /usr/bin/python3)")
    try:
        import joblib  # noqa: F401
    except ImportError:
        if multi:
            sys.exit("open3d_reconstruction.py: python3-joblib is missing (scripts/install-deps --peers)")
    examples = a.o3d_examples or os.path.join(os.path.dirname(o3d.__file__), "examples")

    rows = read_associations(a.dataset)
    if a.eval_only:
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
        summary["pose_graphs"] = graph_stats(o3d, os.path.join(out, "input"), TEMPLATES, summary["n_fragments"])
        evaluate(a, out, rows, summary)
        return
    if os.path.exists(out):
        shutil.rmtree(out)
    inp, logs = os.path.join(out, "input"), os.path.join(out, "logs")
    os.makedirs(logs)
    t_prep = time.time()
    config_path, config = build_input(rows, inp, intr, a, multi)
    system = copy_system(examples, os.path.join(out, "system"))
    prep_s = time.time() - t_prep
    print(f"open3d_reconstruction: {len(rows)} frames of {name}, camera {cam} {intr} (raw images, pinhole), "
          f"Open3D {o3d.__version__}, multi_threading {multi}, OMP_NUM_THREADS {a.threads}; output {out}", flush=True)

    env = dict(os.environ, OMP_NUM_THREADS=str(a.threads), OMP_WAIT_POLICY="PASSIVE", MPLBACKEND="Agg")
    times, failed = {}, None
    for step in STEPS:
        log = os.path.join(logs, step + ".log")
        t0 = time.time()
        with open(log, "w") as lf:
            r = subprocess.run([sys.executable, "run_system.py", "--config", config_path, "--" + step],
                               cwd=system, env=env, stdout=lf, stderr=subprocess.STDOUT)
        times[step] = time.time() - t0
        print(f"  {step:9s} {times[step]:8.1f} s  (exit {r.returncode}, log {log})", flush=True)
        if r.returncode != 0:
            failed = step
            with open(log) as lf:
                tail = lf.read().splitlines()[-25:]
            print("\n".join("    | " + ln for ln in tail), file=sys.stderr)
            break
    total_s = sum(times.values())
    n_fragments = int(math.ceil(len(rows) / float(a.frames_per_fragment)))
    summary = {"dataset": a.dataset, "frames": len(rows), "camera": cam, "intrinsics_fx_fy_cx_cy": intr,
               "images": "raw images (not undistorted), pinhole intrinsic" + (" (freiburg1 colour is distorted)" if cam == "fr1" else ""),
               "open3d_version": o3d.__version__, "config": config, "threads": a.threads,
               "patch": {"file": PATCH_FILE, "old": PATCH_OLD, "new": PATCH_NEW, "issue": "isl-org/Open3D#6119"},
               "prep_s": prep_s, "step_s": times, "total_s": total_s, "s_per_frame": total_s / len(rows),
               "n_fragments": n_fragments, "failed_step": failed}
    try:
        summary["pose_graphs"] = graph_stats(o3d, inp, TEMPLATES, n_fragments)
    except Exception as e:  # diagnostics only
        summary["pose_graphs"] = {"error": repr(e)}
    traj_log = os.path.join(inp, TEMPLATES["template_global_traj"])
    if failed is None and not os.path.exists(traj_log):
        failed = "integrate (no scene/trajectory.log)"
        summary["failed_step"] = failed
    if failed is None:
        poses = read_log(traj_log)
        if len(poses) != len(rows):
            summary["failed_step"] = failed = f"trajectory has {len(poses)} poses for {len(rows)} frames"
    if failed is None:
        tum = os.path.join(out, "open3d.tum")
        with open(tum, "w") as f:
            f.write("# Open3D 0.16 reconstruction system, scene/trajectory.log (camera-to-world), colour time stamps\n")
            f.write("# timestamp tx ty tz qx qy qz qw\n")
            for (t_rgb, _, _, _), T in zip(rows, poses):
                f.write("%s %.10f %.10f %.10f %.12f %.12f %.12f %.12f\n" % (t_rgb, *T[:3, 3], *quat(T[:3, :3])))
    if failed is not None:
        with open(os.path.join(out, "summary.json"), "w") as f:
            json.dump(summary, f, indent=1, default=str)
        print(f"open3d_reconstruction: FAILED at {failed}; see {logs}", file=sys.stderr)
        sys.exit(1)
    evaluate(a, out, rows, summary)


def read_tum(path):
    import numpy as np
    out = []
    with open(path) as f:
        for line in f:
            if not line.strip() or line.startswith("#"):
                continue
            v = [float(x) for x in line.split()]
            x, y, z, w = v[4:8]
            n = math.sqrt(x * x + y * y + z * z + w * w)
            x, y, z, w = x / n, y / n, z / n, w / n
            T = np.eye(4)
            T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
            T[:3, 3] = v[1:4]
            out.append((v[0], T))
    return out


def per_pair_errors(est_path, gt_path, max_dt=0.02):
    """Consecutive-frame RPE (evaluate_rpe.py's ominus form), ground truth = nearest stamp within max_dt
    (recon eval's association for these sets: 100 Hz ground truth, no stamp contention). Returns the
    pairs with the largest translation error and the largest rotation error."""
    import bisect
    import numpy as np
    est, gt = read_tum(est_path), read_tum(gt_path)
    gts = [t for t, _ in gt]
    assoc = []
    for t, E in est:
        k = bisect.bisect_left(gts, t)
        best = min((j for j in (k - 1, k) if 0 <= j < len(gt)), key=lambda j: abs(gts[j] - t))
        if abs(gts[best] - t) < max_dt:
            assoc.append((t, E, gt[best][1]))
    pairs = []
    for (t0, E0, G0), (t1, E1, G1) in zip(assoc, assoc[1:]):
        err = (np.linalg.inv(E0) @ E1) @ np.linalg.inv(np.linalg.inv(G0) @ G1)
        rot = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(err[:3, :3]) - 1) / 2))))
        ref_rot = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace((np.linalg.inv(G0) @ G1)[:3, :3]) - 1) / 2))))
        pairs.append({"stamp_0": "%.6f" % t0, "stamp_1": "%.6f" % t1, "trans_error_m": float(np.linalg.norm(err[:3, 3])),
                      "rot_error_deg": rot, "reference_rot_deg": ref_rot})
    if not pairs:
        return None
    return {"pairs": len(pairs), "worst_trans": max(pairs, key=lambda p: p["trans_error_m"]),
            "worst_rot": max(pairs, key=lambda p: p["rot_error_deg"]),
            "over_5cm_or_3deg": sum(1 for p in pairs if p["trans_error_m"] > 0.05 or p["rot_error_deg"] > 3.0)}


def evaluate(a, out, rows, summary):
    tum = os.path.join(out, "open3d.tum")
    ev_path = os.path.join(out, "eval.json")
    gt = os.path.join(a.dataset, "groundtruth.txt")
    r = subprocess.run([a.recon, "eval", tum, gt, "--json", ev_path], capture_output=True, text=True)
    with open(os.path.join(out, "logs", "eval.txt"), "w") as f:
        f.write(r.stdout + r.stderr)
    if r.returncode != 0:
        summary["failed_step"] = "recon eval: " + (r.stderr.strip() or r.stdout.strip())
    else:
        with open(ev_path) as f:
            summary["eval"] = json.load(f)
        summary["eval_command"] = f"{a.recon} eval {tum} {gt} --json {ev_path}"
        summary["per_pair"] = per_pair_errors(tum, gt)
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1, default=str)
    if summary.get("failed_step"):
        print(f"open3d_reconstruction: FAILED at {summary['failed_step']}", file=sys.stderr)
        sys.exit(1)
    print(r.stdout, end="")
    summary_line(os.path.basename(os.path.normpath(a.dataset)), len(rows), summary)


def summary_line(name, frames, summary):
    ev, times, total_s, pp = summary["eval"], summary["step_s"], summary["total_s"], summary["per_pair"]
    ate = 100 * ev["ate"]["trans_m"]["rmse"]
    rs = ev["rpe_seconds"]
    rpe = ("%.2f cm / %.2f deg" % (100 * rs["trans_m"]["rmse"], rs["rot_deg"]["rmse"])) if rs["num_pairs"] else "n/a"
    wt, wr = pp["worst_trans"], pp["worst_rot"]
    worst = "%.2f cm (%s-%s) / %.2f deg (%s-%s; reference %.2f deg)" % (
        100 * wt["trans_error_m"], wt["stamp_0"], wt["stamp_1"], wr["rot_error_deg"], wr["stamp_0"], wr["stamp_1"],
        wr["reference_rot_deg"])
    print(f"{name}: Open3D reconstruction system: ATE RMSE {ate:.2f} cm (max {100 * ev['ate']['trans_m']['max']:.2f}), "
          f"RPE 1 s {rpe}, RPE 1 frame {100 * ev['rpe_frames']['trans_m']['rmse']:.2f} cm / "
          f"{ev['rpe_frames']['rot_deg']['rmse']:.2f} deg, worst 1-frame jump {worst}, "
          f"{pp['over_5cm_or_3deg']} of {pp['pairs']} pairs off by > 5 cm or 3 deg, "
          f"total {total_s:.1f} s ({', '.join('%s %.1f' % kv for kv in times.items())}), "
          f"{total_s / frames:.2f} s/frame, {ev['num_associated']}/{frames} poses associated")
    g = summary.get("pose_graphs", {})
    for fr in g.get("fragments", []):
        raw, opt = fr.get("raw", {}), fr.get("optimized", {})
        print(f"  fragment {fr['fragment']}: {raw.get('nodes')} frames, {fr.get('odometry_identity')} identity (failed) "
              f"odometry edges, keyframe loop edges {raw.get('loop_edges')} -> {opt.get('loop_edges')} after pruning")
    for tag in ("global_raw", "global_optimized", "refined_raw", "refined_optimized"):
        if tag in g:
            print(f"  scene {tag}: {g[tag]['nodes']} fragments, {g[tag]['odometry_edges']} odometry edges, "
                  f"{g[tag]['loop_edges']} loop edges {g[tag]['loop_pairs']}")


if __name__ == "__main__":
    main()
