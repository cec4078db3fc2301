# slam6d scenario "loop" (seed 001): the sensor comes back to where it started, so the chained
# odometry has drifted by the end and a loop closure (place recognition, seed 004) lets the pose
# graph spread the error over the loop. Synthetic circle 2.5 m from the wall with Kinect-like
# noise (exact ground truth); the real loop (TUM fr3/cabinet) needs other feature settings and is
# slam6d_loop_cabinet.yaml.
# Run all scenarios and print the table:  bash benchmarks/accuracy/slam6d_table.sh build
schema_version: 1
job: {name: slam6d_loop, workspace: ../../workspace/slam6d_loop, seed: 42}
sessions:
  - name: synthetic_loop
    source: synthetic
    synthetic: {preset: far, trajectory: loop, num_frames: 120, step_m: 0.03, step_deg: 2.0, noise: {enabled: true}}
stages:
  extract_frames:
    max_depth_m: 8.0
  refine_bundle:
    loops: {min_separation_frames: 20}
