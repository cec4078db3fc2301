# The three 3DTK corridor scans registered with slam6d's own settings (seed 001; `bin/slam6D --metascan dat`
# with its defaults, the run that wrote the scans' .frames: benchmarks/accuracy/slam6d_reference_icp.py
# reproduces those files): point-to-point ICP, closest points within 25 cm (-d 25), at most 50 iterations
# (-i 50) without an early stop (slam6d's --epsICP 1e-5 cm rarely stops it first), no reduction (2 mm voxels
# keep every return), the scan grid's normals, each pair from the scans' .pose odometry (slam6d's extrapolation
# gives the same relative start), then each scan against the union of the scans before it (--metascan), no
# global relaxation (slam6d's default -I 0). Run: build/bin/recon run config/jobs/slam6d_3dtk.yaml
# What each setting does to the result: benchmarks/accuracy/results/2026-12-18-laser-pipeline.md (3DTK section).
schema_version: 1
job: {name: slam6d_3dtk, workspace: ../../workspace/slam6d_3dtk}
sessions:
  - {name: corridor, source: uos, path: ../../../shared/data/3dtk_slam6d_example_scans}
stages:
  align_pairs:
    laser:
      voxel_size_m: 0.002
      radius_schedule_voxels: [125]
      icp: {method: point_to_point, max_iterations: 50, transformation_epsilon: 0, fitness_epsilon: 0}
  refine_bundle:
    laser:
      metascan: true
      relax: false
      voxel_size_m: 0.002
      normal_radius_m: 0
      metascan_icp:
        method: point_to_point
        max_correspondence_distance_m: 0.25
        max_iterations: 50
        transformation_epsilon: 0
        fitness_epsilon: 0
        cloud: {voxel_size_m: 0.002}
