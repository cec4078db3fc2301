# Seed 000's experiment, "near" scene (~0.8 m): SURF matches between consecutive frames, the
# angle filter, lift to 3-D, then the distance, area and curvature filters with the paper's
# thresholds (5 deg, 10 cm around the mean, 0.25 cm^2 on nearest-neighbour triangles), no RANSAC.
# A synthetic scene at the paper's distance (exact ground truth) and, when present, a real
# session at a similar depth. Run:  build/bin/recon run config/experiments/paper_near.yaml --until align_pairs
# The table columns (SURF matches, after angle, 3-D pairs, after the three filters) are the
# columns matches, after_angle, after_lift, after_curvature of 30_correspondences/stats.csv.
schema_version: 1
job: {name: paper_near, workspace: ../../workspace/paper_near, seed: 42}
sessions:
  - name: synthetic_near
    source: synthetic
    synthetic: {preset: near, trajectory: trail, num_frames: 20, noise: {enabled: true}}
  - name: tum_fr1_desk          # real, median depth ~1.1 m (the nearest real set)
    source: tum
    path: ../../../shared/data/tum_fr1_desk_9frames
    optional: true
stages:
  filter_correspondences:
    picture_every: 5
    filters:
      steps: [angle, lift, distance, area, curvature]
      angle: {threshold_deg: 5.0, centre: mean}
      distance: {threshold_m: 0.10, centre: mean}
      area: {threshold_m2: 2.5e-5, relative_tolerance: 0.0, selection: nearest}
