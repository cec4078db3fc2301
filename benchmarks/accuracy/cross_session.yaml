# The cross-session benchmark (benchmarks/accuracy/cross_session.sh): every real RGB-D session of
# ../shared/data with the generic job, i.e. the folder, the source and the camera the source gives
# (TUM: by folder name; 7-Scenes and Open3D: their files) and nothing else. Paths relative to this file.
schema_version: 1
job: {name: cross_session, workspace: ../../workspace/cross_session, threads: 2}
sessions:
  - {name: tum_fr1_rpy_450_649, source: tum, path: ../../../shared/data/tum_fr1_rpy_450_649, optional: true}
  - {name: tum_fr1_desk_9frames, source: tum, path: ../../../shared/data/tum_fr1_desk_9frames, optional: true}
  - {name: tum_fr3_cabinet_58keyframes, source: tum, path: ../../../shared/data/tum_fr3_cabinet_58keyframes, optional: true}
  - {name: sevenscenes_redkitchen_first250, source: sevenscenes, path: ../../../shared/data/sevenscenes_redkitchen_first250, optional: true}
  - {name: open3d_testdata_rgbd, source: open3d, path: ../../../shared/data/open3d_testdata_rgbd, optional: true}
