#!/usr/bin/python3
"""slam6d's sequential ICP re-implemented on a uos scan folder, to read the 3DTK .frames files.

What slam6d (3DTK, `bin/slam6D [options] dir`, src/slam6d/slam6D.cc and icp6D.cc) does by default,
written here from its documented behaviour, in its own units and frame (cm, left-handed):
  - every scan's points moved to the world by its .pose (EulerToMatrix4: R = Rx Ry Rz, degrees);
  - reduction: none by default (-r V: one point per V-cm octree voxel, its centre);
  - scan i from its .pose, extrapolated by the correction of scan i-1 (T_{i-1} T_{i-1,pose}^-1 applied
    on the left; -p switches this off), then ICP against scan i-1 (or the union of scans 0..i-1 with
    --metascan): every point of scan i paired with the closest point of the model within -d (25 cm),
    a closed-form point-to-point step (Horn's quaternion; SVD here, the same minimiser), applied on
    the left; at most -i (50) iterations; stop when the pairs' RMS before the step changed by less
    than --epsICP (1e-5 cm) from both of the last two iterations;
  - the .frames file gets a line after the FIRST iteration and, only if it converged, the end pose
    (anim = -1, the default): a scan that hits the iteration limit keeps its first-iteration pose as
    its last .frames line.
Prints, per scan, the pose after the first iteration and the final pose against every .frames line,
and the scan-to-scan steps (translation cm, rotation deg) of the chosen poses against the .frames'
last lines, the metric of tests/e2e/laser_pipeline_test.cc.
With --compare TUM... (a session's 40_pairwise/ or 50_refined/trajectory.tum: right-handed, metres, as
pipeline/sources/laser_scan.cc converts uos) each trajectory's steps are printed against the .frames and
against this run's final (slam6d's own ICP carried to its iteration limit) poses.
With --consistency, each step's clouds are scored at every pose set (.frames, this run's final, the
--compare trajectories) in both directions: slam6d's own cost (RMS of closest points within -d) and the
point-to-plane RMS and share of points within 5 cm (normals of the model within 10 cm); then the
point-to-plane Hessian at this run's final step (its weakest direction, the corridor axis) and the
point-to-plane RMS with the later scan moved along that direction.
  /usr/bin/python3 benchmarks/accuracy/slam6d_reference_icp.py ../shared/data/3dtk_slam6d_example_scans \
      [--dist 25] [--iter 50] [--eps 1e-5] [--reduce 0] [--metascan] [--trustpose] [--max-range 3000] \
      [--compare WS/SESSION/50_refined/trajectory.tum ...] [--consistency]
"""
import argparse
import glob
import os

import numpy as np
from scipy.spatial import cKDTree


def euler_to_matrix4(pos, theta_deg):
    a, b, c = np.radians(theta_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rx @ ry @ rz, pos
    return T


def read_pose(path):
    v = [float(x) for x in open(path).read().split()]
    return euler_to_matrix4(v[0:3], v[3:6])


def read_frames(path):
    out = []
    for line in open(path):
        v = [float(x) for x in line.split()]
        if len(v) >= 16:
            out.append((np.array(v[:16]).reshape(4, 4).T, int(v[16]) if len(v) > 16 else -1))
    return out


def read_scan(path, max_range):
    lines = open(path).read().splitlines()
    start = 1 if 'x' in lines[0] else 0  # '360 x 225' header
    p = np.loadtxt(lines[start:], dtype=np.float64)[:, :3]
    if max_range > 0:
        p = p[np.linalg.norm(p, axis=1) < max_range]
    return p


def reduce_voxels(p, voxel):
    if voxel <= 0:
        return p
    keys = np.floor(p / voxel).astype(np.int64)
    uniq = np.unique(keys, axis=0)
    return (uniq + 0.5) * voxel


def apply(T, p):
    return p @ T[:3, :3].T + T[:3, 3]


def point_point_step(model, data):
    cm, cd = model.mean(axis=0), data.mean(axis=0)
    H = (data - cd).T @ (model - cm)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1, 1, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cm - R @ cd
    return T


def icp(model_world, cur_local, T, dist, iters, eps):
    """Returns (pose after the first iteration, final pose, iterations, converged)."""
    tree = cKDTree(model_world)
    ret = prev = 0.0
    first = None
    for it in range(iters):
        prev_prev, prev = prev, ret
        data = apply(T, cur_local)
        d, idx = tree.query(data, distance_upper_bound=dist)
        ok = np.isfinite(d)
        if ok.sum() <= 3:
            return first if first is not None else T, T, it, False
        ret = np.sqrt(np.mean(d[ok] ** 2))
        T = point_point_step(model_world[idx[ok]], data[ok]) @ T
        if it == 0:
            first = T.copy()
        if abs(ret - prev) < eps and abs(ret - prev_prev) < eps:
            return first, T, it + 1, True
    return first, T, iters, False


def pose_error(A, B):
    E = np.linalg.inv(B) @ A
    return np.linalg.norm(E[:3, 3]), np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))


def step_error(A0, A1, B0, B1):
    return pose_error(np.linalg.inv(A0) @ A1, np.linalg.inv(B0) @ B1)


def quat_to_r(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_tum_as_uos(path):
    """TUM poses (right-handed, m) back to uos (left-handed: y flipped, cm)."""
    F = np.diag([1.0, -1.0, 1.0])
    out = []
    for line in open(path):
        if line.startswith('#') or not line.strip():
            continue
        v = [float(x) for x in line.split()[1:8]]
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = F @ quat_to_r(*v[3:7]) @ F, 100.0 * (F @ np.array(v[0:3]))
        out.append(T)
    return out


def print_steps(name, P, ref):
    errs = [step_error(P[i], P[i + 1], ref[i], ref[i + 1]) for i in range(len(P) - 1)]
    print(f'  {name}: ' + ', '.join(f'{i}->{i + 1} {t:.3f} cm / {r:.4f} deg' for i, (t, r) in enumerate(errs)) +
          f'; max {max(e[0] for e in errs):.3f} cm / {max(e[1] for e in errs):.4f} deg')


def normals_of(p, radius):
    import open3d as o3d
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=30))
    return np.asarray(pc.normals)


class StepScorer:
    """Scores a step (pose of scan b in scan a's frame) on the two scans' clouds, both directions."""

    def __init__(self, a, b, dist):
        self.pts, self.dist = (a, b), dist
        self.trees = (cKDTree(a), cKDTree(b))
        self.normals = (normals_of(a, 10.0), normals_of(b, 10.0))

    def one_way(self, m, data):
        d, idx = self.trees[m].query(data, distance_upper_bound=self.dist)
        ok = np.isfinite(d)
        p2p = np.sqrt(np.mean(d[ok] ** 2))
        r = np.einsum('ij,ij->i', data[ok] - self.pts[m][idx[ok]], self.normals[m][idx[ok]])
        near = np.abs(r) < 5.0
        return p2p, np.sqrt(np.mean(r[np.abs(r) < 10.0] ** 2)), near.sum() / len(data)

    def score(self, a_from_b):
        f = self.one_way(0, apply(a_from_b, self.pts[1]))
        r = self.one_way(1, apply(np.linalg.inv(a_from_b), self.pts[0]))
        return [(x + y) / 2 for x, y in zip(f, r)]

    def hessian(self, a_from_b):
        data = apply(a_from_b, self.pts[1])
        d, idx = self.trees[0].query(data, distance_upper_bound=10.0)
        ok = np.isfinite(d)
        n, q = self.normals[0][idx[ok]], data[ok]
        J = np.hstack([n, np.cross(q, n)])
        return J.T @ J


def consistency(local, sets, dist):
    for i in range(len(local) - 1):
        sc = StepScorer(local[i], local[i + 1], dist)
        print(f'step {i}->{i + 1}: slam6d cost (RMS of closest points within {dist:g} cm) / point-to-plane RMS within '
              f'10 cm / share within 5 cm, mean of both directions')
        for name, P in sets:
            p2p, p2pl, share = sc.score(np.linalg.inv(P[i]) @ P[i + 1])
            print(f'  {name}: {p2p:.4f} cm / {p2pl:.4f} cm / {share:.4f}')
        final = np.linalg.inv(sets[1][1][i]) @ sets[1][1][i + 1]
        w, V = np.linalg.eigh(sc.hessian(final)[:3, :3])
        axis = V[:, 0] * np.sign(V[2, 0] or 1)
        print(f'  translation Hessian eigenvalues (point-to-plane, at the final step) '
              f'{", ".join(f"{x / w.sum():.4f}" for x in w)} of the trace; weakest direction {np.round(axis, 3)}')
        row = []
        for off in (-8, -4, -2, -1, 0, 1, 2, 4, 8):
            M = np.eye(4)
            M[:3, 3] = off * axis
            row.append(f'{off:+d} cm {sc.score(M @ final)[1]:.4f}')
        print('  point-to-plane RMS (cm) with scan b moved along it: ' + ', '.join(row))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('folder')
    ap.add_argument('--dist', type=float, default=25.0, help='-d: closest-point max distance, cm')
    ap.add_argument('--iter', type=int, default=50, help='-i: max ICP iterations')
    ap.add_argument('--eps', type=float, default=1e-5, help='--epsICP, cm (RMS change)')
    ap.add_argument('--reduce', type=float, default=0.0, help='-r: octree voxel size, cm (0 = none)')
    ap.add_argument('--metascan', action='store_true')
    ap.add_argument('--trustpose', action='store_true', help='-p: no odometry extrapolation')
    ap.add_argument('--max-range', type=float, default=0.0, help='drop points farther than this, cm (0 = keep)')
    ap.add_argument('--compare', nargs='*', default=[], help='pipeline TUM trajectories to compare')
    ap.add_argument('--points-from', default='', help="a session's 10_frames: its laser/*.points.f32 as the scans")
    ap.add_argument('--consistency', action='store_true', help='score every pose set on the clouds')
    a = ap.parse_args()

    stems = sorted(f[:-3] for f in glob.glob(os.path.join(a.folder, 'scan*.3d')))
    pose = [read_pose(s + '.pose') for s in stems]
    frames = [read_frames(s + '.frames') for s in stems]
    if a.points_from:  # the pipeline's per-pixel points (right-handed, m) back to uos
        local = []
        for k in range(len(stems)):
            q = np.fromfile(os.path.join(a.points_from, 'laser', f'{k:06d}.points.f32'), dtype=np.float32)
            q = q.reshape(-1, 3).astype(np.float64)
            q = q[np.any(q != 0, axis=1)] * np.array([100.0, -100.0, 100.0])
            local.append(reduce_voxels(q[np.linalg.norm(q, axis=1) < a.max_range] if a.max_range > 0 else q, a.reduce))
    else:
        local = [reduce_voxels(read_scan(s + '.3d', a.max_range), a.reduce) for s in stems]
    T = [p.copy() for p in pose]
    first = [T[0].copy()]
    info = ['world']
    for i in range(1, len(stems)):
        if not a.trustpose:
            T[i] = T[i - 1] @ np.linalg.inv(pose[i - 1]) @ T[i]
        model = np.vstack([apply(T[k], local[k]) for k in range(i)]) if a.metascan else apply(T[i - 1], local[i - 1])
        f, T[i], n, conv = icp(model, local[i], T[i], a.dist, a.iter, a.eps)
        first.append(f)
        info.append(f'{n} iterations, {"converged" if conv else "iteration limit"}')
    print(f'# slam6d reference ICP: -d {a.dist} -i {a.iter} --epsICP {a.eps} -r {a.reduce} '
          f'{"--metascan " if a.metascan else ""}{"-p " if a.trustpose else ""}max-range {a.max_range}; '
          f'points per scan {[len(p) for p in local]}')
    for i, s in enumerate(stems):
        print(f'{os.path.basename(s)}: {info[i]}')
        for k, (F, typ) in enumerate(frames[i]):
            d1, r1 = pose_error(first[i], F)
            d2, r2 = pose_error(T[i], F)
            print(f'  .frames line {k + 1} (type {typ}): first iteration - line {d1:.3f} cm / {r1:.4f} deg, '
                  f'final - line {d2:.3f} cm / {r2:.4f} deg')
    last = [f[-1][0] for f in frames]
    rule = [T[i] if 'converged' in info[i] or i == 0 else first[i] for i in range(len(T))]
    print('steps vs .frames (last lines):')
    for name, P in (('final', T), ('first iteration unless converged (the .frames rule)', rule),
                    ('odometry (.pose)', pose)):
        print_steps(name, P, last)
    sets = [('.frames', last), ('this run\'s final', T), ('odometry (.pose)', pose)]
    for path in a.compare:
        P = read_tum_as_uos(path)
        sets.append((path, P))
        print(f'{path}:')
        print_steps('vs .frames', P, last)
        print_steps('vs this run\'s final', P, T)
    if a.consistency:
        consistency(local, sets, a.dist)


if __name__ == '__main__':
    main()
