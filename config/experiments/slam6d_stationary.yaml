# slam6d scenario "stationary sensor" (seed 001): the sensor never moves, so every estimated
# motion is error; the ATE measures the noise floor of odometry and refinement. Synthetic with
# Kinect-like noise and exact ground truth.
# Run all scenarios and print the table:  bash benchmarks/accuracy/slam6d_table.sh build
schema_version: 1
job: {name: slam6d_stationary, workspace: ../../workspace/slam6d_stationary, seed: 42}
sessions:
  - name: synthetic_stationary
    source: synthetic
    synthetic: {preset: middle, trajectory: stationary, num_frames: 30, noise: {enabled: true}}
stages:
  refine_bundle:
    loops: {min_separation_frames: 10}
