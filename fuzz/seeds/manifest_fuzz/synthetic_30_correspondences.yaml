stage: filter_correspondences
producer_version: rgbd-recon 0.1.0 correspondences/1
config_hash: cf3240a8bfb0c42fd744f6de0284875cc1a24a85fc97656e54892e5887fdcbb9
created_utc: 2026-12-18T16:34:24Z
digest: 0fbc19a3bd2821c37d6bc9f9dfca0a89b09edd90082ef4a0a054d3bc6fd901b4
counts:
  failed_items: 0
  kept_correspondences: 5444
  pairs: 5
  pairs_failed: 0
  quality_angle_rejected_false: 3
  quality_angle_rejected_true: 0
  quality_area_rejected_false: 2
  quality_area_rejected_true: 0
  quality_curvature_rejected_false: 0
  quality_curvature_rejected_true: 7
  quality_distance_rejected_false: 6
  quality_distance_rejected_true: 0
  quality_kept_false: 0
  quality_kept_true: 5444
  quality_pairs: 5
  quality_ransac_rejected_false: 8
  quality_ransac_rejected_true: 379
  quality_true_inliers: 5830
timings_s:
  filtering_thread_seconds: 0.028294
  matching_thread_seconds: 0.209592
  prepare_thread_seconds: 0.009487
  total: 0.488201
inputs:
  features: 920c04258e673740b807c5efd63ed7729b58288b7d1a936da130408413725723
  frames: 1bc4a1b8dae4bda54c930c35df42b6306021b97140d4ce292994618b65651dae
outputs:
  000000_000001.corr: 40c5d8ef5b13727a7653bd05e8f854b509d936a69d5d5b815ca42ed6e94eed64
  000001_000002.corr: 7d479dad4df871a748e0ee5251874fffc861b9fb79a9ca4c5370fc30deb67b88
  000002_000003.corr: 086d335a1725fd06c4eecb9a38db800840348e012b24463c695ad1e424d176d2
  000003_000004.corr: 9df071cdc69e1de6839468e9617dbe948788256d77af88d93fa7a1153e6b70d8
  000004_000005.corr: 9627e33361ed33d84d5fdd0a1b2291ee2767372cf9f005dee0f59175ebca44fd
  pairs.tsv: 574dc6da3d3c363402993cbebc86404317ec08351e6cc7d77a1947dc5241fe18
  pictures/000000_000001.png: e5be1188f61eb6ac79ea7646bd1a16e5896b4698ad22f0b4fd6fd85f6767b8d4
  quality.csv: a316cdbb1bf219c6d2db31bf73c2844bbe1426e967db4c67798340f15023a4ef
  stats.csv: 62dd11728b93f34a565dfcf8a8acf361eda59ed3dbaa57742c0d7b03915150a9
options:
  pairs:
    mode: consecutive
    window: 1
  matching:
    ratio: 0.8
    mutual: true
    method: brute
    use_laplacian: true
    max_distance: 0.0
    kdtree_trees: 4
    kdtree_checks: 64
  filters:
    steps: [angle, lift, distance, area, curvature, ransac]
    angle:
      threshold_deg: 5.0
      std_factor: 0.0
      centre: mean
      max_iterations: 20
      min_pairs: 3
    lift:
      min_depth_m: 0.0
      max_depth_m: 0.0
    distance:
      threshold_m: 0.1
      std_factor: 0.0
      centre: median
      max_iterations: 20
      min_pairs: 3
    rigid_distance:
      tolerance_m: 0.03
      relative_tolerance: 0.05
      partners: 40
      min_agree_fraction: 0.5
      max_iterations: 3
      min_pairs: 4
    area:
      threshold_m2: 0.000025
      relative_tolerance: 0.1
      selection: random
      triangles_per_point: 24
      max_bad_fraction: 0.75
      adaptive: true
      max_iterations: 5
      min_pairs: 5
    curvature:
      radius_m: 0.04
      max_samples_per_axis: 11
      min_neighbors: 8
      max_difference: 0.06
      reject_undefined: false
    ransac:
      method: paper_goodsac
      inlier_threshold_m: 0.15
      p_good: 0.8
      p_fail: 0.0001
      goodsac_candidates: 50
      goodsac_max_kept: 50
      goodsac_min_spread_m: 0.05
      kmeans_rotation_scale_m: 1.0
      confidence: 0.9999
      min_iterations: 10
      max_iterations: 2000
      refine: true
      refine_iterations: 2
      refine_sigma_factor: 3.0
      refine_min_threshold_m: 0.002
      residual_scale: depth_squared
      kept_sigma_factor: 5.0
      kept_max_residual_m: 0.0
      weighted_refit: false
    min_matches: 8
    min_with_depth: 6
    min_inliers: 6
  picture_every: 50
  true_inlier_m: 0.02
  max_failed_fraction: 0.5
tools:
  ceres: 2.1.0
  compiler: gcc 12.2.0
  eigen: 3.4.0
  opencv: 4.6.0
  pcl: 1.13.0
