# slam6d scenario "trail" (seed 001): the sensor moves along a path and never returns, so drift
# accumulates and only overlapping views farther apart than the odometry window can constrain it.
# Synthetic trail with a yaw/pitch/roll wobble and Kinect-like noise (exact ground truth) and,
# when ../shared is present, the first 100 frames of the real 7-Scenes red kitchen.
# Run all scenarios and print the table:  bash benchmarks/accuracy/slam6d_table.sh build
schema_version: 1
job: {name: slam6d_trail, workspace: ../../workspace/slam6d_trail, seed: 42}
sessions:
  - name: synthetic_trail
    source: synthetic
    synthetic: {preset: middle, trajectory: trail, num_frames: 60, step_m: 0.02, step_deg: 1.0, noise: {enabled: true}}
  - name: sevenscenes_kitchen
    source: sevenscenes
    path: ../../../shared/data/sevenscenes_redkitchen_first250
    optional: true
    frames: {last: 99}
stages:
  refine_bundle:
    loops: {min_separation_frames: 20}
