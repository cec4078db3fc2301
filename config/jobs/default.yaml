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
  # A real session as a user would declare it: the folder and the source; the camera comes from
  # the folder name (TUM fr1), the readout time and depth noise from align_pairs' estimate
  # (40_pairwise/sensor_estimate.yaml).
  - name: tum_fr1_rpy
    source: tum
    path: ../../../shared/data/tum_fr1_rpy_450_649
    optional: true
