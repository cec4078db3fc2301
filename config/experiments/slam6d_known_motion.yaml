# slam6d scenario "known motion" (seed 001): the sensor is moved by a known, pure translation
# (2 cm per frame along the wall, no rotation), so each pairwise estimate can be compared with the
# exact displacement. Synthetic with Kinect-like noise and exact ground truth.
# Run all scenarios and print the table:  bash benchmarks/accuracy/slam6d_table.sh build
schema_version: 1
job: {name: slam6d_known_motion, workspace: ../../workspace/slam6d_known_motion, seed: 42}
sessions:
  - name: synthetic_translation
    source: synthetic
    synthetic: {preset: middle, trajectory: trail, num_frames: 40, step_m: 0.02, step_deg: 0.0, noise: {enabled: true}}
stages:
  refine_bundle:
    loops: {min_separation_frames: 15}
