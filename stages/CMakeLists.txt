# One library per stage of the stage table (pipeline/stage/stage_table.h): stages/<name>/*.cc, on
# the stage framework. What each stage's code uses beyond the framework (no stage links another:
# a stage that reads another's options includes its header-only stages/<stage>/<stage>_options.h):
set(calibrate_extrinsics_DEPS   recon_calib recon_sources fmt::fmt opencv_imgcodecs)
set(extract_frames_DEPS         recon_sources recon_calib)
set(cache_features_DEPS         recon_features)
set(filter_correspondences_DEPS recon_correspondence recon_registration)  # align_pairs_options.h: its fallback
set(align_pairs_DEPS            recon_registration recon_eval fmt::fmt recon_features)
set(refine_bundle_DEPS          recon_optim recon_retrieval recon_eval fmt::fmt recon_features recon_correspondence)
set(fuse_map_DEPS               recon_fusion recon_eval opencv_imgproc)

recon_stage_table()
set(all_stage_libs)
foreach(name ${RECON_STAGE_NAMES})
  if(NOT DEFINED ${name}_DEPS)
    message(FATAL_ERROR "stages/CMakeLists.txt: say what stage ${name} links (set(${name}_DEPS ...))")
  endif()
  recon_stage(${name} DEPS ${${name}_DEPS})
  list(APPEND all_stage_libs recon_stage_${name})
endforeach()
set(RECON_ALL_STAGE_LIBS ${all_stage_libs} CACHE INTERNAL "all stage libraries")
