# Runtime benchmarks (google-benchmark): benchmarks/runtime/<module>_<what>_bench.cc links recon_<module>.
# Run on demand (make bench), never as tests.
find_package(benchmark REQUIRED)
file(GLOB benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/runtime/*_bench.cc)
if(NOT TARGET recon_synthetic_pair)  # tests/support, built with the tests
  list(FILTER benches EXCLUDE REGEX ".*/correspondence_filters_bench\\.cc$")
endif()
foreach(b ${benches})
  get_filename_component(n ${b} NAME_WE)
  string(REGEX MATCH "^[a-z]+" module ${n})
  add_executable(${n} ${b})
  target_link_libraries(${n} PRIVATE recon_${module} recon_sources benchmark::benchmark)
  target_compile_definitions(${n} PRIVATE RECON_SHARED_DATA="${RECON_SHARED_DIR}/data")
  set_target_properties(${n} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endforeach()
# Accuracy / quality benchmarks are plain executables: benchmarks/accuracy/<module>_<what>.cc
file(GLOB accs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/accuracy/*.cc)
foreach(b ${accs})
  get_filename_component(n ${b} NAME_WE)
  string(REGEX MATCH "^[a-z]+" module ${n})
  add_executable(${n} ${b})
  target_link_libraries(${n} PRIVATE recon_${module} recon_sources)
  target_compile_definitions(${n} PRIVATE RECON_SHARED_DATA="${RECON_SHARED_DIR}/data")
  set_target_properties(${n} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endforeach()

if(TARGET correspondence_filters_bench)
  target_link_libraries(correspondence_filters_bench PRIVATE recon_synthetic_pair)
endif()

# OpenCV's HashTSDF is the in-run peer of the fusion benchmarks.
foreach(t fusion_bench fusion_accuracy)
  if(TARGET ${t})
    target_link_libraries(${t} PRIVATE opencv_rgbd)
    target_compile_definitions(${t} PRIVATE RECON_BENCH_OPENCV_RGBD=1)
  endif()
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/peers/CMakeLists.txt)
  add_subdirectory(peers)
endif()
# The slam6d scenarios report ATE through eval/trajectory_metrics.h.
if(TARGET optim_slam6d_scenarios)
  target_link_libraries(optim_slam6d_scenarios PRIVATE recon_eval)
endif()
# The laser image benchmark runs our SURF on bearing-angle images.
if(TARGET sources_laser_images_bench)
  target_link_libraries(sources_laser_images_bench PRIVATE recon_features)
endif()
