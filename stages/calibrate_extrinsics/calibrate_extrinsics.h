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
// The job runner runs the stage for camera_lidar sessions only (other sessions have nothing to
// calibrate yet: 7-Scenes colour_from_depth is not implemented) and stops such a session after it.
#pragma once

#include "pipeline/calib/extrinsic_calibration.h"
#include "pipeline/stage/stage.h"

namespace recon {

// Binds stages.calibrate_extrinsics of the job (throws ConfigError naming the key).
ExtrinsicCalibrationOptions CalibrateExtrinsicsOptionsFromJob(const JobSpec& job);
const StageDef& CalibrateExtrinsicsStage();

}  // namespace recon
