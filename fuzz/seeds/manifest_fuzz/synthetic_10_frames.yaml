stage: extract_frames
producer_version: rgbd-recon 0.1.0 frames/3
config_hash: a51d3c22ab46b829b81b33aca5641c301538f73d46e93a948e406b1834abcdff
created_utc: 2026-12-18T16:34:23Z
digest: 1bc4a1b8dae4bda54c930c35df42b6306021b97140d4ce292994618b65651dae
counts:
  failed_items: 0
  frames: 6
  frames_listed: 6
  frames_with_reference_pose: 6
  undistorted: 0
timings_s:
  extract: 4.077867
  render_synthetic: 3.186688
  total: 4.098118
inputs:
  source: synthetic renderer revision 2
outputs:
  color/000000.png: ec55e404863db1fc4cce79200438b8d647ab61e3d159175ab32026c731244180
  color/000001.png: 8bb864e70f272074b179998f8109395147432222a69bdb7f97222fce16762d02
  color/000002.png: 3729b24bb90c70223765204929e864b4458891962c63d96d360d51ecce5c9036
  color/000003.png: af47680bc0217a562262398f901b3c275f2a34720278c2108dd7b2da2cd5f884
  color/000004.png: fd51defefbede7f14b52b117b2a1021455dddf0b518abade63d52240f997d9eb
  color/000005.png: ccd6fe81a2eef2ee98556f19cf0fcac37019414d7a9902e16cf3ba18e75877ba
  depth/000000.exr: adeea89c94c1279ff870ded0b00e2e2d6bdcc084e10da4acf88000000d541293
  depth/000001.exr: 88a4d5db4e9072d25d3b7ae6c5fb0f17cb7a2b046d90747b4fec5414eeb8ac6f
  depth/000002.exr: 957dd1cb0358cf597784a578c7001e447a4e6b8cd521967f871343e2574d396d
  depth/000003.exr: 35dcb973e4c1e33242eb9364edfa5ae443dbce7ea4b851097fcd72883a846412
  depth/000004.exr: 589c8336c3cc80be2394a569b55ce7edabbfb3d2aaf7d471ae2272c10fec8525
  depth/000005.exr: 4f212ab0361dfd47e77d3ee69b3d412bc69f17ea431e47e6cd6fe198d0f029f1
  frames.idx: 77e013e3fb6dbf9c8202db0686a0d9cda949d77e07ae897669c429c04ee8d1bd
  frames.tsv: a6bda1e53b5150e66e81fac175453fe30580f641da48c449312b2dcc560525d9
  intrinsics.yaml: 67347d90798fb40ea14b84e8dee34ba835c2f8284bfd7d2c0efcc8ad9ae65aa4
  reference.tum: b254995464f8ad0907e0acc8b5481bd90625a60a637cd07325796e7af651c2d2
options:
  max_frames: 0
  min_depth_m: 0.1
  max_depth_m: 8.0
  undistort: auto
  association_max_dt_s: 0.02
  max_failed_fraction: 0.1
  png_compression: 1
tools:
  ceres: 2.1.0
  compiler: gcc 12.2.0
  eigen: 3.4.0
  opencv: 4.6.0
  pcl: 1.13.0
