#!/usr/bin/env python3
"""Does an odometry's per-pair error follow the colour/depth capture-time offset?

For every consecutive pair of an estimated TUM trajectory: the relative-pose error against the
ground truth (rotation deg, translation m), the reference angular speed omega (deg/s) and the
frames' depth delays d (depth minus colour timestamp, from associations.txt). Prints the
correlation of the errors with omega, omega*|d_i - d_j| and omega*(|d_i| + |d_j|), and the error
RMS below / above the median of omega*|d_i - d_j|. pipeline/registration/capture_timing.h quotes
it for tum_fr1_rpy_450_649.

  /usr/bin/python3 benchmarks/accuracy/capture_timing_correlation.py \\
      WORKSPACE/SESSION/40_pairwise/trajectory.tum ../shared/data/tum_fr1_rpy_450_649
"""
import os
import sys

import numpy as np
from scipy.spatial.transform import Rotation


def load(path):
    rows = [[float(x) for x in line.split()] for line in open(path) if line.strip() and not line.startswith("#")]
    return np.array(rows)


def matrix(row):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(row[4:8]).as_matrix()
    m[:3, 3] = row[1:4]
    return m


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    est = load(sys.argv[1])
    data = sys.argv[2]
    gt = load(os.path.join(data, "groundtruth.txt"))
    delay = {}
    for line in open(os.path.join(data, "associations.txt")):
        if line.startswith("#") or not line.strip():
            continue
        f = line.split()
        delay[round(float(f[0]), 6)] = float(f[2]) - float(f[0])

    def gt_at(t):
        i = min(np.searchsorted(gt[:, 0], t), len(gt) - 1)
        return matrix(gt[i]) if abs(gt[i, 0] - t) < 0.02 else None

    err, x = [], []
    for a, b in zip(est[:-1], est[1:]):
        ga, gb = gt_at(a[0]), gt_at(b[0])
        if ga is None or gb is None:
            continue
        rel_est = np.linalg.inv(matrix(a)) @ matrix(b)
        rel_gt = np.linalg.inv(ga) @ gb
        e = np.linalg.inv(rel_gt) @ rel_est
        rot = np.degrees(np.linalg.norm(Rotation.from_matrix(e[:3, :3]).as_rotvec()))
        omega = np.degrees(np.linalg.norm(Rotation.from_matrix(rel_gt[:3, :3]).as_rotvec())) / (b[0] - a[0])
        da, db = delay.get(round(a[0], 6), 0.0), delay.get(round(b[0], 6), 0.0)
        err.append([rot, np.linalg.norm(e[:3, 3])])
        x.append([omega, omega * abs(da - db), omega * (abs(da) + abs(db))])
    err, x = np.array(err), np.array(x)
    print(f"pairs {len(err)}, rotation error RMS {np.sqrt((err[:, 0] ** 2).mean()):.3f} deg, "
          f"translation error RMS {100 * np.sqrt((err[:, 1] ** 2).mean()):.3f} cm")
    for c, name in enumerate(["omega", "omega*|d_i - d_j|", "omega*(|d_i| + |d_j|)"]):
        print(f"correlation with {name:22s} rotation {np.corrcoef(x[:, c], err[:, 0])[0, 1]:+.2f}  "
              f"translation {np.corrcoef(x[:, c], err[:, 1])[0, 1]:+.2f}")
    lo = x[:, 1] < np.median(x[:, 1])
    for k, unit, scale in [(0, "deg", 1), (1, "cm", 100)]:
        print(f"error RMS below / above the median omega*|d_i - d_j|: "
              f"{scale * np.sqrt((err[lo, k] ** 2).mean()):.3f} / {scale * np.sqrt((err[~lo, k] ** 2).mean()):.3f} {unit}")


if __name__ == "__main__":
    main()
