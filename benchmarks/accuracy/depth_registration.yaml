# 7-Scenes' unregistered colour and depth (issue 19), benchmarks/accuracy/depth_registration.sh: the same
# session with the depth used as it is (identity colour_from_depth, the colour camera taken as the depth
# camera) and registered into the colour camera with the calibrate_extrinsics stage's estimate. Otherwise
# the generic job (the camera the source gives). Paths relative to this file.
schema_version: 1
job: {name: depth_registration, workspace: ../../workspace/depth_registration, threads: 2}
sessions:
  - {name: sevenscenes_identity, source: sevenscenes, path: ../../../shared/data/sevenscenes_redkitchen_first250, optional: true}
  - name: sevenscenes_estimated
    source: sevenscenes
    path: ../../../shared/data/sevenscenes_redkitchen_first250
    optional: true
    camera: {depth_registration: estimated}
