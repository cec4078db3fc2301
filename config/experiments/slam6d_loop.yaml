# slam6d scenario "loop" (seed 001): the sensor comes back to where it started, so the chained
# odometry has drifted by the end and a loop closure (place recognition, seed 004) lets the pose
# graph spread the error over the loop. Synthetic circle with Kinect-like noise (exact ground
# truth) and, when ../shared is present, the real TUM fr3 loop around a cabinet (58 keyframes).
# Run:  build/bin/recon run config/experiments/slam6d_loop.yaml --until refine_bundle
# Table: bash benchmarks/accuracy/slam6d_table.sh build
schema_version: 1
job: {name: slam6d_loop, workspace: ../../workspace/slam6d_loop, seed: 42}
sessions:
  - name: synthetic_loop
    source: synthetic
    synthetic: {preset: far, trajectory: loop, num_frames: 120, step_m: 0.03, step_deg: 2.0, noise: {enabled: true}}
  - name: tum_fr3_cabinet
    source: tum
    path: ../../../shared/data/tum_fr3_cabinet_58keyframes
    optional: true
stages:
  extract_frames:
    max_depth_m: 8.0
  refine_bundle:
    loops: {min_separation_frames: 20}
