# slam6d scenario "loop", real: TUM fr3/cabinet, 58 keyframes ~0.7 s apart around a cabinet
# (wide baseline, low texture, JPEG colour). Needs a lower SURF threshold (94 keypoints per frame
# at the default), no 2-D angle filter (it assumes small motion), a 5 cm RANSAC gate, and
# tolerance for failed pairs (a failed pair splits the graph; split-off frames are marked).
# Run all scenarios and print the table:  bash benchmarks/accuracy/slam6d_table.sh build
schema_version: 1
job: {name: slam6d_loop_cabinet, workspace: ../../workspace/slam6d_loop_cabinet, seed: 42}
sessions:
  - name: tum_fr3_cabinet
    source: tum
    path: ../../../shared/data/tum_fr3_cabinet_58keyframes
    optional: true
stages:
  extract_frames: {max_depth_m: 8.0}
  cache_features: {detector: {surf: {hessian_threshold: 0.05}}}
  filter_correspondences:
    max_failed_fraction: 1.0
    filters: {steps: [lift, rigid_distance, ransac], ransac: {inlier_threshold_m: 0.05}}
  align_pairs: {max_failed_fraction: 1.0}
  refine_bundle:
    loops: {min_separation_frames: 10, min_inliers: 6}
    # Bundle adjustment off here: 16 of the 57 pairs have too few feature matches (aligned by ICP
    # rescue), so the feature tracks join those frames through a handful of matches, and BA, which
    # has no pose prior from the graph, bends them (figures:
    # benchmarks/accuracy/results/2026-12-18-figures-from-comments.md).
    bundle_adjustment: {enabled: false}
