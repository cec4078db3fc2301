# Seed 002 (Dahinden): targetless camera / range-sensor extrinsics from the reference perturbed by
# 3 degrees about every axis (the PJLab repository's protocol), on the PJLab and KITTI frames of
# ../shared/data and a synthetic rig; our default (edges) beside the thesis' method (paper).
# Not a recon job: `make reproduce` runs the benchmark program below with these arguments.
benchmark: calib_extrinsics
args: pjlab,kitti,synthetic -
