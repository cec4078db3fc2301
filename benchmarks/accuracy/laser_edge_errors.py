#!/usr/bin/python3
"""Per-edge error of a laser session's relaxation edges against the exact poses.

Reads 50_refined/graph.g2o (EDGE_SE3:QUAT i j = i_from_j, information with rotation rows scaled by 2)
and 10_frames/reference.tum of a session workspace; prints a Markdown table grouped by the edge's
index gap |j - i|: count, RMS translation / rotation error of the edges against the truth, the RMS
one-sigma the edges' information claims, and the normalised error chi2 / 6 (1 = honest weights);
then the same for the refined and odometry poses' scan-to-scan steps.
  /usr/bin/python3 benchmarks/accuracy/laser_edge_errors.py WORKSPACE/SESSION
"""
import sys

import numpy as np


def quat_to_r(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose(v):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = quat_to_r(*v[3:7]), v[0:3]
    return T


def read_tum(path):
    out = []
    for line in open(path):
        if line.startswith('#') or not line.strip():
            continue
        out.append(pose([float(x) for x in line.split()[1:8]]))
    return out


def log_so3(R):
    a = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    if a < 1e-12:
        return np.zeros(3)
    return a / (2 * np.sin(a)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def main():
    d = sys.argv[1]
    ref = read_tum(d + '/10_frames/reference.tum')
    rows = {}
    for line in open(d + '/50_refined/graph.g2o'):
        f = line.split()
        if not f or f[0] != 'EDGE_SE3:QUAT':
            continue
        i, j = int(f[1]), int(f[2])
        vals = [float(x) for x in f[3:]]
        i_from_j = pose(vals[0:7])
        info = np.zeros((6, 6))
        k = 7
        for r in range(6):
            for c in range(r, 6):
                info[r, c] = info[c, r] = vals[k]
                k += 1
        S = np.diag([1, 1, 1, 0.5, 0.5, 0.5])  # undo the g2o rotation scaling (quaternion vs angle)
        info = S @ info @ S
        e = np.linalg.inv(np.linalg.inv(ref[i]) @ ref[j]) @ i_from_j
        r6 = np.concatenate([e[:3, 3], log_so3(e[:3, :3])])
        cov = np.linalg.inv(info)
        rows.setdefault(abs(j - i), []).append(
            (np.linalg.norm(r6[:3]), np.degrees(np.linalg.norm(r6[3:])), np.sqrt(np.trace(cov[:3, :3])),
             np.degrees(np.sqrt(np.trace(cov[3:, 3:]))), float(r6 @ info @ r6) / 6))
    print('| index gap | edges | RMS error (cm / deg) | RMS claimed sigma (cm / deg) | mean chi2/6 |')
    print('|---|---|---|---|---|')
    for gap in sorted(rows):
        a = np.array(rows[gap])
        print('| %d | %d | %.3f / %.4f | %.3f / %.4f | %.1f |' %
              (gap, len(a), 100 * np.sqrt(np.mean(a[:, 0]**2)), np.sqrt(np.mean(a[:, 1]**2)),
               100 * np.sqrt(np.mean(a[:, 2]**2)), np.sqrt(np.mean(a[:, 3]**2)), np.mean(a[:, 4])))
    for name, path in (('odometry (40_pairwise)', '/40_pairwise/trajectory.tum'),
                       ('refined (50_refined)', '/50_refined/trajectory.tum')):
        est = read_tum(d + path)
        t, r = [], []
        for k in range(1, len(ref)):
            e = np.linalg.inv(np.linalg.inv(ref[k - 1]) @ ref[k]) @ (np.linalg.inv(est[k - 1]) @ est[k])
            t.append(np.linalg.norm(e[:3, 3]))
            r.append(np.degrees(np.linalg.norm(log_so3(e[:3, :3]))))
        print('%s steps: RMS %.3f cm / %.4f deg, max %.3f cm / %.4f deg' %
              (name, 100 * np.sqrt(np.mean(np.square(t))), np.sqrt(np.mean(np.square(r))), 100 * max(t), max(r)))


if __name__ == '__main__':
    main()
