# The default job (`make run`): a synthetic session with exact ground truth, always, and the shared
# real TUM fr1/rpy session when ../shared/data is next to this checkout.
# Every key and its default: config/defaults.yaml. Paths are relative to this file.
schema_version: 1
job:
  name: default
  workspace: ../../workspace/default
  threads: 0
  seed: 42
sessions:
  - name: synthetic_middle_trail
    source: synthetic
    synthetic:
      preset: middle
      trajectory: trail
      num_frames: 60
      noise: {enabled: true}
  - name: tum_fr1_rpy
    source: tum
    path: ../../../shared/data/tum_fr1_rpy_450_649
    optional: true
    # TUM fr1's Kinect colour camera has a rolling shutter; a 30 ms readout (top to bottom row) is
    # what this session's odometry supports (pipeline/registration/capture_timing.h). The
    # depth/colour time offsets come from associations.txt. Calibrated on this very session;
    # figures: benchmarks/accuracy/results/2026-12-18-figures-from-comments.md.
    sensor_timing: {colour_readout_s: 0.03}
    # The effective noise of a keypoint's depth here is far above the Kinect's random error (the
    # default 1.425e-3 z^2): misregistration of depth and colour at edges and what the timing model
    # leaves add to it. Calibrated on this very session (align_pairs' weighted fit); figures:
    # benchmarks/accuracy/results/2026-12-18-figures-from-comments.md.
    sensor_noise: {depth_sigma_coeff_per_m: 1.0e-2}
stages:
  extract_frames:
    max_depth_m: 8.0
  filter_correspondences:
    # Each frame with the next two: the odometry still chains the consecutive pairs; the (i, i+2)
    # pairs add redundant edges and longer feature tracks for refine_bundle's bundle adjustment.
    pairs: {mode: window, window: 2}
    filters:
      # The kept set claims its matches agree with the estimated motion within 1.4 cm. Without the
      # cap, kept Kinect matches beyond 2 m (depth noise and quantisation of 2-3 cm there) fail the
      # 2 cm truth of quality.csv (pipeline/correspondence/ransac.h); figures:
      # benchmarks/accuracy/results/2026-12-18-figures-from-comments.md.
      ransac: {kept_max_residual_m: 0.014}
