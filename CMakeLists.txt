# rgbd-recon: offline batch RGB-D reconstruction.
# C is enabled on purpose: PCL's VTK config asks for MPI::MPI_C at generate time.
cmake_minimum_required(VERSION 3.18)
project(rgbd_recon VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_program(CCACHE ccache)
if(CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE})
endif()

# Instruction set of every target. x86-64-v3 (AVX2, FMA; Intel Haswell / AMD Excavator and later)
# makes SURF and matching markedly faster than the x86-64 baseline
# (benchmarks/runtime/results/2026-12-18-figures-from-comments.md); the programs refuse to start on
# a CPU without it (apps/cli/process_setup.h). Use x86-64 for older cluster nodes, native for this
# machine only, empty for the compiler's default.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(RECON_ARCH "x86-64-v3" CACHE STRING "-march= of all targets (x86-64-v3, x86-64, native, or empty)")
else()
  set(RECON_ARCH "" CACHE STRING "-march= of all targets (empty = compiler default)")
endif()
if(RECON_ARCH)
  add_compile_options(-march=${RECON_ARCH})
endif()
# Eigen needs one EIGEN_MAX_ALIGN_BYTES in everything linked together: Debian's PCL and Ceres were
# built for the x86-64 baseline (16), so AVX code here keeps 16 and uses unaligned packets.
add_compile_definitions(EIGEN_MAX_ALIGN_BYTES=16)

option(RECON_WITH_PCL "Build the PCL-based ICP refinement and PLY read-back" ON)
option(RECON_BUILD_TESTS "Build unit and e2e tests" ON)
option(RECON_BUILD_BENCHMARKS "Build google-benchmark runtime benchmarks" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(RECON_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "Folder with the shared real data (data/)")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d flann rgbd)
find_package(OpenMP REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(Ceres REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(OpenSSL REQUIRED)  # libcrypto: SHA-256 of artifacts (pipeline/io/file_util.h)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)  # PNG inflate (pipeline/io/png_fast_read.h)
find_package(JPEG REQUIRED)  # libjpeg: JPEG streams checked whole, warnings as errors (pipeline/io/color_image.h)
if(RECON_WITH_PCL)
  find_package(PCL 1.10 REQUIRED COMPONENTS common io kdtree search registration filters features)
endif()

include(cmake/recon_helpers.cmake)

# One library per pipeline module (pipeline/<module>/*.cc); dependency direction as in DESIGN.md:
# core -> io/config -> algorithms -> stage framework -> stages -> driver -> apps.
recon_module(core      DEPS Eigen3::Eigen opencv_core)
recon_module(io        DEPS recon_core fmt::fmt OpenEXR::OpenEXR OpenEXR::OpenEXRCore PkgConfig::LIBDEFLATE JPEG::JPEG OpenSSL::Crypto yaml-cpp opencv_imgcodecs)
recon_module(config    DEPS recon_core recon_io yaml-cpp fmt::fmt)
recon_module(sources   DEPS recon_core recon_io recon_config fmt::fmt opencv_imgproc opencv_imgcodecs opencv_calib3d)
recon_module(features  DEPS recon_core recon_io recon_config fmt::fmt opencv_features2d opencv_imgproc)
recon_module(correspondence DEPS recon_core recon_io recon_config fmt::fmt recon_features opencv_flann)
recon_module(registration   DEPS recon_core recon_io recon_config recon_correspondence fmt::fmt opencv_rgbd)
recon_module(retrieval DEPS recon_core recon_io recon_config recon_correspondence recon_registration)
recon_module(optim     DEPS recon_core recon_io recon_config recon_registration fmt::fmt Ceres::ceres)
recon_module(fusion    DEPS recon_core recon_io recon_config fmt::fmt)
recon_module(calib     DEPS recon_core recon_io recon_config recon_sources fmt::fmt Ceres::ceres yaml-cpp opencv_imgproc opencv_imgcodecs opencv_calib3d)
recon_module(eval      DEPS recon_core recon_io recon_config fmt::fmt opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
recon_module(stage     DEPS recon_core recon_io recon_config)
# The manifest records the library versions in clear (pipeline/io/manifest.cc, ToolVersions).
set(recon_pcl_version none)
if(RECON_WITH_PCL)
  set(recon_pcl_version ${PCL_VERSION})
endif()
set_property(SOURCE pipeline/io/manifest.cc APPEND PROPERTY COMPILE_DEFINITIONS
             RECON_CERES_VERSION="${Ceres_VERSION}" RECON_PCL_VERSION="${recon_pcl_version}")
if(RECON_WITH_PCL AND TARGET recon_registration)
  target_include_directories(recon_registration SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(recon_registration PRIVATE ${PCL_LIBRARIES})
  target_compile_definitions(recon_registration PUBLIC RECON_WITH_PCL=1)
endif()
# The laser scan readers (pipeline/sources/laser_scan.cc) read .pcd and .ply through PCL I/O.
if(RECON_WITH_PCL AND TARGET recon_sources)
  target_include_directories(recon_sources SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(recon_sources PRIVATE ${PCL_LIBRARIES})
  target_compile_definitions(recon_sources PRIVATE RECON_SOURCES_WITH_PCL=1)
endif()
# The files that instantiate PCL templates are built for the ISA of Debian's PCL: under AVX, PCL's
# transforms.hpp loads Eigen 4x4 doubles with 32-byte aligned AVX loads, which 16-byte Eigen
# alignment (above) does not give (and GICP calls it directly, so it cannot be kept out). Their Eigen,
# PCL and std template copies stay private to them (recon_private_isa, cmake/recon_helpers.cmake): the
# same templates built for x86-64-v3 elsewhere have other packet sizes, and a shared weak symbol let the
# linker run one ISA's copy for the other's callers (an ASan stack-buffer-overflow in Eigen's gemm under
# PCL's point-to-plane ICP). RECON_PCL_ARCH: that ISA's flag, also for the tests that include PCL
# (tests/CMakeLists.txt); empty when everything is built for it anyway.
set(RECON_PCL_ARCH "")
if(RECON_ARCH AND NOT RECON_ARCH STREQUAL "x86-64")
  set(RECON_PCL_ARCH "-march=x86-64")
  recon_private_isa(recon_registration ${RECON_PCL_ARCH} pipeline/registration/icp_pcl.cc
                    pipeline/registration/global_registration.cc)
  recon_private_isa(recon_sources ${RECON_PCL_ARCH} pipeline/sources/laser_scan.cc)
endif()

# Stages: one library per row of pipeline/stage/stage_table.h (stages/<stage>/*.cc); above them the
# driver (job runner, status, defaults) and the command-line front doors (apps/).
add_subdirectory(stages)
recon_module(driver    DEPS ${RECON_ALL_STAGE_LIBS} recon_sources)
add_subdirectory(apps)

if(RECON_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RECON_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
