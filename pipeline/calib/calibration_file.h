// Calibration files a camera + range-sensor rig already has: the camera intrinsics and the
// camera_from_lidar extrinsic (p_cam = T p_lidar; camera frame x right, y down, z forward; metres).
//
// Formats (one "KEY: numbers" line each; detected from the keys):
//  - KITTI object/raw calib (P0..P3, R0_rect, Tr_velo_to_cam): the camera is image_2 (P2 = K [I | t2]
//    in the rectified frame of camera 0), so camera_from_lidar = [I | K^-1 P2.col(3)] * R0_rect *
//    Tr_velo_to_cam, no distortion (the images are rectified). Image size is not in the file (0).
//  - PJLab / OpenCalib calib.txt: K (3x3 row-major), D (k1 k2 p1 p2 [k3], OpenCV order), T (3x4
//    row-major, LiDAR -> camera). Image size 0.
// Errors: InputError naming the file and the 1-based line (unreadable file, a line that is not
// "KEY: numbers", a wrong count of numbers, missing keys, a rotation that is not orthonormal).
#pragma once

#include <Eigen/Core>
#include <string>

#include "pipeline/core/camera.h"

namespace recon {

struct RigCalibration {
  Intrinsics camera;                  // width = height = 0 unless known
  Eigen::Matrix4d camera_from_lidar;  // rigid, metres
  std::string format;                 // "kitti" | "pjlab"
};

RigCalibration ReadRigCalibrationFile(const std::string& path);

// The KITTI chain as a 3x4 projection of a Velodyne point to image_2 pixels (P2 R0_rect Tr_velo_to_cam),
// straight from the file (for checking the decomposition above).
Eigen::Matrix<double, 3, 4> ReadKittiVeloToImage2(const std::string& path);

}  // namespace recon
