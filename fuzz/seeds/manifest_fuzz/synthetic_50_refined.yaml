stage: refine_bundle
producer_version: rgbd-recon 0.1.0 refined/3
config_hash: 8203b87520a83f00f740a7a171d82ad8236ca827a98e10521070abfb021e13d1
created_utc: 2026-12-18T16:34:28Z
digest: 9ad0872955de6f7a1b02dfabb8a4322d03cb1a8d29406d00fa63ecc245c149a0
counts:
  ba_landmarks: 1260
  ba_observations: 6139
  failed_items: 0
  frames: 6
  frames_disconnected: 0
  keyframes: 6
  loop_candidates: 0
  loops_accepted: 0
  loops_active: 0
  odometry_edges: 5
  window_edges: 0
  window_edges_inactive: 0
timings_s:
  bundle_adjustment: 0.141377
  loop_detection: 2.755314
  loop_ranking: 2.755286
  pose_graph: 0.001271
  total: 3.000403
inputs:
  correspondences: 0fbc19a3bd2821c37d6bc9f9dfca0a89b09edd90082ef4a0a054d3bc6fd901b4
  features: 920c04258e673740b807c5efd63ed7729b58288b7d1a936da130408413725723
  frames: 1bc4a1b8dae4bda54c930c35df42b6306021b97140d4ce292994618b65651dae
  pairwise: 68b09c5fec61f711c1435d2cf67785e63d119272265ae5ee828f4a5b9e567ea8
outputs:
  ate_error.png: bb61eebbb286ff4170620ad52c1d9b5f9439ca8cba1f7559e0a5bc20af1ee297
  ceres_report.txt: b34cc08c59e0a13949b72f31b78cf4ee38804e333d58d2dee12e781506b7fb34
  frames.tsv: c7debc2170dab816d3f6db208e9858ef1473a9fdd5114f31c33d5160e25c433a
  graph.g2o: 5bcf6f3847d1357e88be785632ee8db64b6baf74299ea174fd04c8441df8286e
  graph_ceres.g2o: 4fdb33bb14f6bc5004f0a7de255e355b013f8e63c2fc3b0a38042feeb9cadaf1
  loops.tsv: 5c5d9249a3601ceec02c1da43317001eb6b499c71de92ef8b78f552f272337d9
  metrics.json: cb14678d5f52f89752528574488dbba3fa5cf5c6e88c5c022bc54912c36bb8a1
  metrics.txt: 982f7277086fed1e938bafa40101947175e20b46f1f07e1cf17cbf4521452633
  refinement.yaml: 35b51894fc16e7db555100d46c16810cd1978fe81d574bae19a57cd8f4c79247
  trajectory.tum: 4605660bb137a8a5edeef7de36fa22c0d1916d2e9d6f266a1da800569d527cdd
  trajectory_pose_graph.tum: 9c6a4ec0fb3494e9ef8e42d98d23e7291b9e3ac0ba673715a97a9cd1e608ad3f
  trajectory_top.png: 7fca8d62ef695094571d6c0fb8e7852190bb054e11386aeefc22c74cc8d405e7
options:
  loops:
    enabled: true
    keyframe_every: 1
    min_separation_frames: 30
    top_k: 3
    min_similarity: 0.05
    ransac_inlier_threshold_m: 0.0
    min_inliers: 20
    max_inlier_rmse_m: 0.02
    vocabulary:
      words: 256
      max_training_descriptors: 20000
      iterations: 10
    score:
      cone_angle_deg: 3.0
      butterworth_order: 3
      d_max_m: 0.0
      min_valid_pairs: 17
      penalty_variance: 9.0
      normalise_by_all: false
      accept_threshold: 0.5
  window_edges: robust
  calibrate_information: true
  pose_graph:
    robust_loss: huber
    loss_scale: 3.0
    robust_loss_on_odometry: false
    outlier_rejection: switchable
    switch_prior_weight: 16.81
    switch_inactive_below: 0.5
    switch_warm_start: true
    resolve_without_inactive: true
    prune_chi2_threshold: 16.81
    max_prune_rounds: 3
    max_iterations: 100
    num_threads: 1
    allow_thread_nondeterminism: false
    linear_solver: sparse_normal_cholesky
    function_tolerance: 1e-12
    gradient_tolerance: 1e-14
    parameter_tolerance: 1e-12
  bundle_adjustment:
    enabled: true
    pose_priors: true
    keep_quantile: 0.99
    pixel_sigma_px: 1.0
    depth_sigma_coeff_per_m: 0.005
    depth_sigma_min_m: 0.01
    use_depth_residual: true
    huber_scale: 1.0
    min_track_length: 3
    conflict_policy: drop
    min_depth_m: 0.05
    structure_first: true
    window_frames: 200
    window_context_frames: 10
    max_iterations: 50
    num_threads: 1
    allow_thread_nondeterminism: false
    linear_solver: sparse_schur
    function_tolerance: 0.00001
    gradient_tolerance: 1e-12
    parameter_tolerance: 1e-10
  evaluation:
    max_dt_s: 0.02
    offset_s: 0.0
    with_scale: false
    rpe_delta_frames: 1
    rpe_delta_s: 1.0
    rpe_time_tolerance_s: 0.1
  laser:
    loops:
      enabled: true
      ranking: scan_context
      min_separation_frames: 10
      max_candidates: 10
      max_keypoints: 500
      min_fitness: 0.3
    metascan: false
    relax: true
    voxel_size_m: 0.03
    metascan_icp:
      method: point_to_plane
      max_correspondence_distance_m: 0.1
      max_iterations: 50
      transformation_epsilon: 1e-10
      fitness_epsilon: 1e-07
      gicp_k_neighbors: 20
      information_sigma_m: 0.01
      information_max_points: 300
      cloud:
        pixel_stride: 4
        voxel_size_m: 0.03
        min_depth_m: 0.1
        max_depth_m: 8.0
        compute_normals: true
        normal_radius_px: 3
        normal_max_depth_jump: 0.05
        normal_min_neighbors: 6
    relaxation:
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
      min_overlap: 0.3
      max_pair_distance_m: 0.0
      max_rounds: 20
      stop_translation_m: 0.0001
      stop_rotation_deg: 0.01
      pose_graph:
        robust_loss: huber
        loss_scale: 3.0
        robust_loss_on_odometry: false
        outlier_rejection: switchable
        switch_prior_weight: 16.81
        switch_inactive_below: 0.5
        switch_warm_start: true
        resolve_without_inactive: true
        prune_chi2_threshold: 16.81
        max_prune_rounds: 3
        max_iterations: 100
        num_threads: 1
        allow_thread_nondeterminism: false
        linear_solver: sparse_normal_cholesky
        function_tolerance: 1e-12
        gradient_tolerance: 1e-14
        parameter_tolerance: 1e-12
tools:
  ceres: 2.1.0
  compiler: gcc 12.2.0
  eigen: 3.4.0
  opencv: 4.6.0
  pcl: 1.13.0
