stage: align_pairs
producer_version: rgbd-recon 0.1.0 pairwise/5
config_hash: 909ec857e1fcf638c0f670099c55606c35f8e642f2e18799794b06b059fd538a
created_utc: 2026-12-18T16:35:09Z
digest: 83d47124a7bc88316685fc51b42ddc81ce7b27aa32cc0223094bf75c2fcf625b
counts:
  failed_items: 0
  frames_bridged: 0
  pairs: 2
  pairs_by_global_registration: 0
  pairs_failed: 0
  pairs_from_sensor_odometry: 2
timings_s:
  align: 7.291328
  total: 7.413562
inputs:
  correspondences: f422a3ebc78c16ba25728101555253413c02d7c8abd41f2c60aeba3c2f7c51c4
  features: 330da265822e5d6d5f171ced2860e508df7d157b8eaaa5f1bc409e398f7ece6a
  frames: a9c1e46f56e25d4a4fe14ab4029547984f382f983caddc9db918199f088a1df7
outputs:
  ate_error.png: ada5ce8f89a497af35007d6c20fa65f504a8d17d937a5702973fe070383973b6
  edges.bin: 4769565b48cdfbccf18e6ed4c5961c665ed3032a9c1e75f5b825287b7eaf2320
  edges.tsv: 5b43c44bc3dd96b973abbf0c6ed5c1f4382d834cfa14355a82752417a339a163
  metrics.json: d523bf009f0e8cc72b0a912850021f24fcdd666584644e343b85e1cc30891182
  metrics.txt: 17df986ea67795a6685750fd7cd2861bbb69b538dbfa9a7109aa16f8bcae25a8
  sensor_estimate.yaml: 31d6bf769f7fdf47d7cc967f1ec81df2a4cdcb2fc090cf7c1cb21b7cd8fc3447
  trajectory.tum: 3199b5c98d505ff44ecd82b8c4be3bb1b5f44d5cb2914e15692a09879d266240
  trajectory_top.png: bba7b2835b327d06a447fc45be25fde8025794a701fc14bb131accd052b2e4bd
options:
  fit:
    max_mse_m2: 0.0004
    max_mean_residual_m: 0.0
    max_iterations: 20
    rejection: sigma
    sigma_factor: 2.5
    drop_fraction: 0.1
    min_inliers: 6
    min_inlier_fraction: 0.2
  weighted_fit:
    enabled: true
    max_iterations: 10
    huber_scale: 2.0
  readmit:
    enabled: true
    max_sigmas: 3.0
    max_residual_m: 0.05
  refine: none
  icp:
    method: point_to_plane
    max_correspondence_distance_m: 0.05
    max_iterations: 30
    transformation_epsilon: 1e-10
    fitness_epsilon: 1e-07
    gicp_k_neighbors: 20
    information_sigma_m: 0.01
    information_max_points: 300
    cloud:
      pixel_stride: 4
      voxel_size_m: 0.0
      min_depth_m: 0.1
      max_depth_m: 8.0
      compute_normals: true
      normal_radius_px: 3
      normal_max_depth_jump: 0.05
      normal_min_neighbors: 6
  information_sigma_m: 0.01
  fallback: icp
  icp_rescue:
    coarse_distance_m: 0.15
    min_fitness: 0.6
    max_inlier_rmse_m: 0.02
  hybrid:
    enabled: true
    min_inliers: 20
    max_inlier_rmse_m: 0.02
  capture_timing:
    compensate: true
    passes: 1
    min_delay_s: 0.0005
  sensor_estimate:
    colour_readout: estimate
    depth_noise: estimate
    depth_readout: tied
    readout_max_s: 0.06
    readout_steps: 7
    max_pairs: 150
    min_correspondences: 200
    min_profile_range: 2.0
    huber_scale: 3.0
  evaluation:
    max_dt_s: 0.02
    offset_s: 0.0
    with_scale: false
    rpe_delta_frames: 1
    rpe_delta_s: 1.0
    rpe_time_tolerance_s: 0.1
  max_failed_fraction: 0.5
  laser:
    voxel_size_m: 0.05
    icp:
      method: point_to_plane
      max_correspondence_distance_m: 0.05
      max_iterations: 50
      transformation_epsilon: 1e-10
      fitness_epsilon: 1e-07
      gicp_k_neighbors: 20
      information_sigma_m: 0.01
      information_max_points: 300
      cloud:
        pixel_stride: 4
        voxel_size_m: 0.0
        min_depth_m: 0.1
        max_depth_m: 8.0
        compute_normals: true
        normal_radius_px: 3
        normal_max_depth_jump: 0.05
        normal_min_neighbors: 6
    radius_schedule_voxels: [10.0, 4.0, 2.0, 1.0]
    min_fitness: 0.3
    global_fallback: true
    global:
      voxel_size_m: 0.15
      normal_radius_m: 0.4
      feature_radius_m: 1.0
      normal_viewpoint: origin
      mutual_filter: true
      inlier_distance_m: 0.15
      edge_similarity: 0.9
      max_iterations: 100000
      confidence: 0.9999
      min_inliers: 8
      seed: 1
      refine_icp: true
      min_fitness: 0.3
      icp:
        method: point_to_plane
        max_correspondence_distance_m: 0.2
        max_iterations: 50
        transformation_epsilon: 1e-10
        fitness_epsilon: 1e-07
        gicp_k_neighbors: 20
        information_sigma_m: 0.01
        information_max_points: 300
        cloud:
          pixel_stride: 4
          voxel_size_m: 0.0
          min_depth_m: 0.1
          max_depth_m: 8.0
          compute_normals: true
          normal_radius_px: 3
          normal_max_depth_jump: 0.05
          normal_min_neighbors: 6
    points:
      icp_method: point_to_point
      radius_schedule_m: [0.05]
      global:
        voxel_size_m: 0.0
        normal_radius_m: 0.3
        feature_radius_m: 0.6
        normal_viewpoint: centroid
        mutual_filter: false
        inlier_distance_m: 0.05
        edge_similarity: 0.9
        max_iterations: 100000
        confidence: 0.9999
        min_inliers: 8
        seed: 1
        refine_icp: true
        min_fitness: 0.3
        icp:
          method: point_to_point
          max_correspondence_distance_m: 0.05
          max_iterations: 30
          transformation_epsilon: 1e-10
          fitness_epsilon: 1e-07
          gicp_k_neighbors: 20
          information_sigma_m: 0.01
          information_max_points: 300
          cloud:
            pixel_stride: 4
            voxel_size_m: 0.0
            min_depth_m: 0.1
            max_depth_m: 8.0
            compute_normals: true
            normal_radius_px: 3
            normal_max_depth_jump: 0.05
            normal_min_neighbors: 6
tools:
  ceres: 2.1.0
  compiler: gcc 12.2.0
  eigen: 3.4.0
  opencv: 4.6.0
  pcl: 1.13.0
