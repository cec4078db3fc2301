# Peer benchmark job (benchmarks/peers/run_peers.sh): our odometry (up to align_pairs) and the
# OpenCV / Open3D peers on the same extracted frames. Real sessions are optional (skipped when
# ../shared/data is absent); the synthetic ones have exact ground truth. Paths relative to this file.
schema_version: 1
job:
  name: peers
  workspace: ../../workspace/peers
  threads: 2
  seed: 42
sessions:
  # Noise-free: checks the peers' transform direction (every method must be near exact here).
  - name: synthetic_middle_trail_exact
    source: synthetic
    synthetic: {preset: middle, trajectory: trail, num_frames: 30, noise: {enabled: false}}
  - name: synthetic_near_trail
    source: synthetic
    synthetic: {preset: near, trajectory: trail, num_frames: 60, noise: {enabled: true}}
  - name: synthetic_middle_trail
    source: synthetic
    synthetic: {preset: middle, trajectory: trail, num_frames: 60, noise: {enabled: true}}
  - name: synthetic_far_trail
    source: synthetic
    synthetic: {preset: far, trajectory: trail, num_frames: 60, noise: {enabled: true}}
  - name: tum_fr1_desk_9frames
    source: tum
    path: ../../../shared/data/tum_fr1_desk_9frames
    optional: true
  - name: tum_fr1_rpy_450_649
    source: tum
    path: ../../../shared/data/tum_fr1_rpy_450_649
    optional: true
  - name: sevenscenes_redkitchen_first250
    source: sevenscenes
    path: ../../../shared/data/sevenscenes_redkitchen_first250
    optional: true
stages:
  extract_frames:
    max_depth_m: 8.0
