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
    # what the data support: align_pairs' odometry on this session, ATE RMSE / per-frame RPE,
    # 1.48 / 0.61 cm without it, 0.88 / 0.39 cm with it (pipeline/registration/capture_timing.h).
    # The depth/colour time offsets (up to 19 ms here) come from associations.txt.
    sensor_timing: {colour_readout_s: 0.03}
    # The effective noise of a keypoint's depth here is far above the Kinect's random error (the
    # default 1.425e-3 z^2): misregistration of depth and colour at edges and what the timing model
    # leaves add to it. align_pairs' weighted fit, odometry ATE RMSE / per-frame RPE on this session:
    # 1.77 / 0.57 cm with the default, 0.88 / 0.39 cm with 1e-2 (3e-3: 1.25 / 0.44, 5e-3: 1.02 / 0.40,
    # 2e-2: 0.87 / 0.41, 5e-2: 0.90 / 0.42). Calibrated on this very session: see the issue notes.
    sensor_noise: {depth_sigma_coeff_per_m: 1.0e-2}
stages:
  extract_frames:
    max_depth_m: 8.0
  filter_correspondences:
    # Each frame with the next two: the odometry still chains the consecutive pairs; the (i, i+2)
    # pairs add redundant edges and longer feature tracks for refine_bundle's bundle adjustment
    # (tum_fr1_rpy refined ATE 1.17 cm with consecutive pairs, 1.08 cm with window 2).
    pairs: {mode: window, window: 2}
    filters:
      # The kept set claims its matches agree with the estimated motion within 1.4 cm. Without the
      # cap, kept Kinect matches beyond 2 m (depth noise and quantisation of 2-3 cm there) fail the
      # 2 cm truth of quality.csv: on tum_fr1_rpy precision 0.802 / recall 0.950 uncapped,
      # 0.957 / 0.876 with it, and align_pairs (unweighted fits on the kept set) improves from ATE
      # RMSE 2.47 cm / RPE(1 s) 4.12 cm to 1.97 cm / 2.97 cm (pipeline/correspondence/ransac.h).
      ransac: {kept_max_residual_m: 0.014}
