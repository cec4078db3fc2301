// In-memory RGB-D frame as the stages see it after extraction.
#pragma once

#include <opencv2/core.hpp>
#include <optional>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"

namespace recon {

struct Frame {
  frame_id_t id = 0;
  timestamp_ns_t timestamp_ns = 0;        // source timestamp of the colour image (the frame's time)
  timestamp_ns_t depth_timestamp_ns = 0;  // of the depth image (TUM: up to +-20 ms off the colour's)
  cv::Mat color;                          // CV_8UC3, BGR (OpenCV order)
  cv::Mat depth_m;                        // CV_32FC1, metres along the optical axis, 0 = invalid
  Intrinsics intrinsics;                  // of the (undistorted) colour image; depth is registered to it
  std::optional<Rigid3d> world_from_cam;  // reference pose when ground truth exists
};

}  // namespace recon
