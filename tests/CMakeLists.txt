find_package(GTest REQUIRED)
include(GoogleTest)

# Test support (synthetic fixtures, pose matchers, temp folders): tests/support/*.cc
file(GLOB support_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cc)
# The synthetic frame pair with ground truth (no gtest) is its own library, for benchmarks too.
list(FILTER support_srcs EXCLUDE REGEX ".*/synthetic_pair\\.cc$")
add_library(recon_synthetic_pair STATIC ${CMAKE_CURRENT_SOURCE_DIR}/support/synthetic_pair.cc)
target_link_libraries(recon_synthetic_pair PUBLIC recon_core opencv_core Eigen3::Eigen)
target_include_directories(recon_synthetic_pair PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_options(recon_synthetic_pair PRIVATE ${RECON_WARNINGS})
if(support_srcs)
  add_library(recon_test_support STATIC ${support_srcs})
  target_link_libraries(recon_test_support PUBLIC recon_core recon_io GTest::gtest)
  target_compile_definitions(recon_test_support PRIVATE
    RECON_SHARED_DATA="${RECON_SHARED_DIR}/data" RECON_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
else()
  add_library(recon_test_support INTERFACE)
endif()
target_include_directories(recon_test_support INTERFACE ${CMAKE_SOURCE_DIR})

# RECON_TESTS: only these test executables (a list of names; empty = all), e.g. the scalar build of
# `make test-scalar`.
set(RECON_TESTS "" CACHE STRING "test executables to build and register (empty = all)")

# Unit tests: tests/unit/<module>_<what>_test.cc links recon_<module> (and what it depends on).
file(GLOB unit_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*_test.cc)
foreach(t ${unit_tests})
  get_filename_component(n ${t} NAME_WE)
  if(RECON_TESTS AND NOT n IN_LIST RECON_TESTS)
    continue()
  endif()
  string(REGEX MATCH "^[a-z]+" module ${n})
  if(NOT TARGET recon_${module})
    message(FATAL_ERROR "unit test ${n}: no pipeline module '${module}' (name tests <module>_<what>_test.cc)")
  endif()
  recon_test(${t} DEPS recon_${module} LABELS unit)
endforeach()
foreach(t correspondence_chain_test correspondence_quality_test retrieval_loop_verification_test)
  if(TARGET ${t})
    target_link_libraries(${t} PRIVATE recon_synthetic_pair)
  endif()
endforeach()
# The laser place database is checked on synthetic rooms scanned by sources/synthetic_laser.h.
if(TARGET retrieval_place_db_test)
  target_link_libraries(retrieval_place_db_test PRIVATE recon_sources)
endif()
# Dense RGB-D alignment is checked on rendered synthetic frames (sources/synthetic.h).
if(TARGET registration_dense_rgbd_test)
  target_link_libraries(registration_dense_rgbd_test PRIVATE recon_sources)
endif()
# Global registration is checked on a real scan read by sources/laser_scan.h.
if(TARGET registration_global_registration_test)
  target_link_libraries(registration_global_registration_test PRIVATE recon_sources)
endif()

# End-to-end tests: run stage libraries and executables on synthetic and shared real data.
file(GLOB e2e_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/e2e/*_test.cc)
foreach(t ${e2e_tests})
  get_filename_component(n ${t} NAME_WE)
  if(RECON_TESTS AND NOT n IN_LIST RECON_TESTS)
    continue()
  endif()
  recon_test(${t} DEPS ${RECON_ALL_STAGE_LIBS} recon_driver LABELS e2e)
endforeach()
# cli_help_test installs the build tree: the generated man page and completion must exist.
if(TARGET cli_help_test)
  add_dependencies(cli_help_test recon_docs)
endif()

# Reliability tests (tests/reliability): the bad-input matrix, locks, signals, kill trials, run
# through the real executables (so they depend on them being built).
file(GLOB reliability_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/reliability/*_test.cc)
foreach(t ${reliability_tests})
  get_filename_component(n ${t} NAME_WE)
  if(RECON_TESTS AND NOT n IN_LIST RECON_TESTS)
    continue()
  endif()
  recon_test(${t} DEPS recon_io LABELS reliability)
  add_dependencies(${n} recon)
endforeach()
# No global symbol defined for two -march settings (the PCL files' template copies stay private):
# a script over the objects of this tree (tests/reliability/isa_symbols_check.sh says how).
if(NOT RECON_TESTS OR isa_symbols_check IN_LIST RECON_TESTS)
  add_test(NAME isa_symbols_check
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reliability/isa_symbols_check.sh ${CMAKE_BINARY_DIR} ${CMAKE_NM})
  set_tests_properties(isa_symbols_check PROPERTIES LABELS reliability)
endif()

# The tests that include PCL: fuse_map_test reads map.ply back with it, sources_range_image_test
# checks our bearing-angle image against pcl::BearingAngleImage. PCL stays private to them, built
# for PCL's ISA (RECON_PCL_ARCH, top CMakeLists.txt) with their template copies private to them.
foreach(t fuse_map_test sources_range_image_test)
  if(RECON_WITH_PCL AND TARGET ${t})
    target_include_directories(${t} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
    target_link_libraries(${t} PRIVATE ${PCL_LIBRARIES})
    target_compile_definitions(${t} PRIVATE RECON_TEST_WITH_PCL=1)
    if(RECON_PCL_ARCH)
      get_target_property(src ${t} SOURCES)
      file(RELATIVE_PATH src ${CMAKE_SOURCE_DIR} ${src})
      recon_private_isa(${t} ${RECON_PCL_ARCH} ${src})
    endif()
  endif()
endforeach()
