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
#pragma once

#include <string>
#include <vector>

#include "pipeline/calib/extrinsic_calibration.h"

namespace recon {

std::string CalibrationYaml(const CalibrationResult& r);
// Throws OutputError when a write fails.
void WriteCalibrationArtifacts(const std::string& dir, const CalibrationResult& r,
                               const std::vector<CalibrationFrame>& frames);

}  // namespace recon
