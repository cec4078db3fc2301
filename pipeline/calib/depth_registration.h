// Registration of a depth image into the colour camera of an unregistered RGB-D sensor (7-Scenes' raw
// Kinect images), with the colour_from_depth extrinsic and the colour intrinsics the calibrate_extrinsics
// stage estimates (05_calibration/extrinsics.yaml, calibration_artifacts.h).
// Frames: p_colour = colour_from_depth * p_depth (metres; camera x right, y down, z forward).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"

namespace recon {

struct DepthRegistration {
  Intrinsics depth_camera;   // pinhole (distortion not modelled)
  Intrinsics colour_camera;  // pinhole; the registered depth has its size
  Eigen::Matrix4d colour_from_depth = Eigen::Matrix4d::Identity();
};

// Reads colour_from_depth, colour_camera and depth_camera of an extrinsics.yaml; InputError names the
// file (missing, not an RGB-D calibration, not converged, a bad matrix).
DepthRegistration ReadDepthRegistration(const std::string& extrinsics_yaml);

// Forward warp with a z-buffer: each valid depth pixel (CV_32FC1 metres along the depth camera's axis,
// 0 = invalid) is moved into the colour camera and written to the nearest colour pixel with its colour-
// camera z; where several land on one pixel the nearest wins (occlusion); pixels nothing lands on are 0.
// Deterministic (one pass in row order, ties keep the first).
cv::Mat RegisterDepthToColour(const cv::Mat& depth_m, const DepthRegistration& r);

// One frame of extract_frames: *depth_m (depth camera) replaced by its registration into the colour camera,
// and the frame's reference pose (world_from_depth, when given) by the colour camera's
// (world_from_depth * inverse(colour_from_depth)), since the extracted frame is the colour camera's.
void RegisterDepthFrame(const DepthRegistration& r, cv::Mat* depth_m, Rigid3d* world_from_cam);

}  // namespace recon
