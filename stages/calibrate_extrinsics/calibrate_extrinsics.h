// Stage calibrate_extrinsics (issue 19): a camera_lidar session (images/<stem> + clouds/<stem>,
// sources/camera_lidar.h) -> the camera_from_lidar extrinsic in 05_calibration/.
//
// Options: stages.calibrate_extrinsics = ExtrinsicCalibrationOptions (pipeline/calib/extrinsic_calibration.h;
// method: edges | paper). Camera: the session's camera block, else the calibration_file's intrinsics
// (image size from the first image). Initial guess: extrinsics.camera_from_lidar, else the
// calibration_file's extrinsic. The scans are read with the session's laser: block (range image layout).
//
// Artifacts (in <workspace>/<session>/05_calibration/, calib/calibration_artifacts.h, each atomic):
//   extrinsics.yaml           camera_from_lidar (row-major 4x4, m; p_cam = T p_lidar), initial guess,
//                             stddev, residuals, warnings, per-frame figures
//   projection_<stem>.jpg     the cloud projected with the initial | estimated extrinsic
//   matches_<stem>.jpg        matched edge features
//   manifest.yaml             written last
// RGB-D sessions with camera.depth_registration: estimated (depth not registered to colour, 7-Scenes):
// depth_frames frames evenly spaced over the session's selected frames; the depth camera (the session's
// camera) plays the range sensor, the start is the identity with the colour camera = the depth camera, and
// the result is colour_from_depth plus the colour camera's intrinsics (focal estimated unless focal: fixed);
// pictures edges_<frame>.jpg (calib/calibration_artifacts.h). extract_frames then registers each depth
// image into the colour camera with it (calib/depth_registration.h).
// The job runner runs the stage for camera_lidar sessions (and stops them after it) and for RGB-D sessions
// with depth_registration: estimated (their later stages run).
#pragma once

#include "pipeline/calib/extrinsic_calibration.h"
#include "pipeline/stage/stage.h"

namespace recon {

// Binds stages.calibrate_extrinsics of the job (throws ConfigError naming the key).
ExtrinsicCalibrationOptions CalibrateExtrinsicsOptionsFromJob(const JobSpec& job);
const StageDef& CalibrateExtrinsicsStage();

}  // namespace recon
