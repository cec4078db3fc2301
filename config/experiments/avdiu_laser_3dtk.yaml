# Seed 001 (Avdiu / slam6d) on real laser scans: the three 3DTK corridor scans of ../shared/data,
# our scan-to-scan transforms (ICP from the odometry and from the identity, global registration,
# metascan + relaxation) against slam6d's own .frames result. Not a recon job: `make reproduce`
# runs the benchmark program below with these arguments.
title: slam6d on the 3DTK example scans (seed 001)
note: Differences from slam6d's .frames (a reference, not ground truth) in cm and degrees.
benchmark: optim_laser_scans
args: 3dtk
