# Seed 000's experiment, "far" scene (~2.5 m): SURF matches between consecutive frames, the
# angle filter, lift to 3-D, then the distance, area and curvature filters with the paper's
# thresholds (5 deg, 10 cm around the mean, 0.25 cm^2 on nearest-neighbour triangles), no RANSAC.
# A synthetic scene at the paper's distance (exact ground truth) and, when present, a real
# session at a similar depth. Run:  build/bin/recon run config/experiments/paper_far.yaml --until align_pairs
# The table columns (SURF matches, after angle, 3-D pairs, after the three filters) are the
# columns matches, after_angle, after_lift, after_curvature of 30_correspondences/stats.csv.
schema_version: 1
job: {name: paper_far, workspace: ../../workspace/paper_far, seed: 42}
sessions:
  - name: synthetic_far
    source: synthetic
    synthetic: {preset: far, trajectory: trail, num_frames: 20, noise: {enabled: true}}
  - name: open3d_livingroom     # rendered with sensor noise, median depth ~1.9 m (the farthest shared set)
    source: open3d
    path: ../../../shared/data/open3d_testdata_rgbd
    optional: true
stages:
  filter_correspondences:
    picture_every: 5
    filters:
      steps: [angle, lift, distance, area, curvature]
      angle: {threshold_deg: 5.0, centre: mean}
      distance: {threshold_m: 0.10, centre: mean}
      area: {threshold_m2: 2.5e-5, relative_tolerance: 0.0, selection: nearest}
