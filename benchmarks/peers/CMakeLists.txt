# Peer programs for benchmarks/peers/run_peers.sh: OpenCV 4.6 cv::rgbd odometry on extracted frames.
# Works two ways:
#   standalone:        cmake -S benchmarks/peers -B build-peers && cmake --build build-peers -j2
#                      (binary: build-peers/opencv_rgbd_odometry)
#   from the project:  add_subdirectory(peers) in benchmarks/CMakeLists.txt (binary: <build>/bench/)
# It depends on OpenCV (core imgproc imgcodecs rgbd), OpenEXR and libdeflate only, not on the recon libraries:
# it reads a 10_frames folder through frames.tsv, intrinsics.yaml and the PNG/EXR files directly,
# the EXR and PNG files with the pipeline's own readers, compiled in (pipeline/io/exr_fast_read.cc,
# pipeline/io/png_fast_read.cc: libdeflate, OpenEXR and OpenCV only).
cmake_minimum_required(VERSION 3.16)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  project(rgbd_recon_peers LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  if(NOT CMAKE_BUILD_TYPE)
    set(CMAKE_BUILD_TYPE Release)
  endif()
  set(peers_output_dir ${CMAKE_BINARY_DIR})
else()
  set(peers_output_dir ${CMAKE_BINARY_DIR}/bench)
endif()

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs rgbd)
find_package(OpenEXR REQUIRED)
find_package(PkgConfig REQUIRED)
if(NOT TARGET PkgConfig::LIBDEFLATE)
  pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
endif()

add_executable(opencv_rgbd_odometry ${CMAKE_CURRENT_SOURCE_DIR}/opencv_rgbd_odometry.cc
               ${CMAKE_CURRENT_SOURCE_DIR}/../../pipeline/io/exr_fast_read.cc
               ${CMAKE_CURRENT_SOURCE_DIR}/../../pipeline/io/png_fast_read.cc)
target_link_libraries(opencv_rgbd_odometry PRIVATE opencv_core opencv_imgproc opencv_imgcodecs opencv_rgbd
                      OpenEXR::OpenEXR OpenEXR::OpenEXRCore PkgConfig::LIBDEFLATE)
target_include_directories(opencv_rgbd_odometry PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../..)
target_compile_options(opencv_rgbd_odometry PRIVATE -Wall -Wextra -Wno-unused-parameter)
set_target_properties(opencv_rgbd_odometry PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${peers_output_dir})
