stage: fuse_map
producer_version: rgbd-recon 0.1.0 map/2
config_hash: 7da88e403d05a3a6c4c52fa0d5bd8394a97f8791f1315c1ce15e9b91f028010d
created_utc: 2026-12-18T16:34:45Z
digest: 4a581f8c1dfc17e2f3bd47da02c4314bb14ef5c931e2f08c2ac6a910a9cda6c6
counts:
  failed_items: 0
  frames_failed: 0
  frames_fused: 6
  frames_without_pose: 0
  memory_bytes: 9681616
  points: 31766
  points_without_normal_dropped: 0
  triangles: 0
  voxels: 32706
timings_s:
  extract: 0.157008
  fuse: 1.208670
  total: 1.707974
  write: 0.122007
inputs:
  frames: 1bc4a1b8dae4bda54c930c35df42b6306021b97140d4ce292994618b65651dae
  poses: 9ad0872955de6f7a1b02dfabb8a4322d03cb1a8d29406d00fa63ecc245c149a0
outputs:
  map.pcd: cdb290e85ac23b063b51d36cbd35a3568addb43f6f79455a399c662723747b17
  map.ply: da574b4713b5908d72c669537a1d1551faab6e33a1b7ef6b9ac920f3876af3b5
  preview_camera.png: 6054ca059b89bc1a20260b8e242851180359f69c614f584085e4ae9256d19b3a
  preview_top.png: 645552b4979314f5e66694e46c9abab98e57ce89d0f1c522c4d2630521ec6006
  stats.yaml: 5ab68211daef8be5ef4d6e166fe225aa5a12ab56ca72018fed7665bbc01468ba
options:
  poses: refined
  pose_max_dt_s: 0.02
  depth_filter:
    min_depth_m: 0.3
    max_depth_m: 4.0
    edge_jump_ratio: 0.04
    edge_radius_px: 1
  noise:
    sigma_base_m: 0.0012
    sigma_quadratic_per_m: 0.0019
    z_ref_m: 0.4
  voxel:
    voxel_size_m: 0.01
    normal_radius_px: 2
    pixel_stride: 1
    min_observations: 1
    surface_projection_radius_m: 0.06
    outlier_removal:
      enabled: false
      k_neighbours: 8
      std_ratio: 2.0
      search_radius_voxels: 2
  mesh: false
  tsdf:
    voxel_size_m: 0.01
    truncation_m: 0.04
    depth_weighting: true
    behind_full_weight_m: 0.0
    behind_full_weight_sigmas: 3.0
    max_behind_m: 0.04
    max_weight: 0.0
    min_weight: 0.000001
  preview: true
  preview_max_px: 1024
  preview_top_clip_m: 0.5
  max_failed_fraction: 0.1
tools:
  ceres: 2.1.0
  compiler: gcc 12.2.0
  eigen: 3.4.0
  opencv: 4.6.0
  pcl: 1.13.0
