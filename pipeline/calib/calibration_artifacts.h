// What the calibrate_extrinsics stage writes to its folder (05_calibration/), so that any front end
// (the stage, the benchmark) writes the same files, each atomically (io/file_util.h):
//   extrinsics.yaml            camera_from_lidar (row-major 4x4, metres; p_cam = T p_lidar), the initial
//                              guess, standard deviations (rotation about camera x y z in deg,
//                              translation in m), residual RMS and count, method, status, warnings,
//                              and per frame: edge points in view, mean edge distance at the start and
//                              at the estimate (px), inlier share, the frame solved alone vs the joint
//                              estimate (deg, m)
//   projection_<frame>.jpg     the cloud projected with the initial (left) and the estimated (right)
//                              extrinsic, coloured by range
//   matches_<frame>.jpg        matched edge features (laser edge points green, nearest image edge red)
// For an RGB-D session (the depth camera as the range sensor) the transform is colour_from_depth
// (p_colour = T p_depth) and the file adds colour_camera (the estimated colour intrinsics: the frames'
// camera with the focal scale) and depth_camera; the pictures are edges_<frame>.jpg: the colour image's
// edges (grey) and the depth edges projected (green) with the initial (left) and the estimate (right).
#pragma once

#include <string>
#include <vector>

#include "pipeline/calib/extrinsic_calibration.h"

namespace recon {

// depth_camera: null for a rig (camera_from_lidar), else the RGB-D file (colour_from_depth).
std::string CalibrationYaml(const CalibrationResult& r, const Intrinsics* depth_camera = nullptr,
                            const Intrinsics* colour_camera = nullptr);
// Throws OutputError when a write fails.
void WriteCalibrationArtifacts(const std::string& dir, const CalibrationResult& r,
                               const std::vector<CalibrationFrame>& frames);
void WriteDepthCalibrationArtifacts(const std::string& dir, const CalibrationResult& r,
                                    const std::vector<CalibrationFrame>& frames, const Intrinsics& depth_camera);

}  // namespace recon
