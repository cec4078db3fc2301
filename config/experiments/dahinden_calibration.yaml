# Seed 002 (Dahinden): targetless camera / range-sensor extrinsics from the reference perturbed by
# 3 degrees about every axis (the PJLab repository's protocol), on the PJLab and KITTI frames of
# ../shared/data and a synthetic rig. Not a recon job: `make reproduce` runs the benchmark program
# below with these arguments.
title: Camera / range-sensor calibration (seed 002)
note: Errors against each set's reference extrinsic from the reference perturbed by 3 degrees about every axis; method edges is our default, paper the thesis' method (weighted 2-D ICP, homography and projection DLT). The thesis publishes no error table for these sets.
benchmark: calib_extrinsics
args: pjlab,kitti,synthetic -
