// Colour/depth capture-time offset ("depth delay") compensation for keypoint 3-D points.
//
// Some sensors deliver colour and depth images taken at different instants: in the TUM RGB-D
// fr1/fr2 recordings the depth image of a frame is up to +-20 ms off its colour image (mean
// |offset| 12.8 ms on tum_fr1_rpy_450_649). A keypoint's 3-D point is its colour pixel
// back-projected at the depth found at that pixel (features/feature_set.h AttachDepth); while
// the camera turns, the depth image saw the scene from elsewhere, so the point is wrong wherever
// depth varies across the image shift (about 4-5 px at 50 deg/s and 15 ms). On tum_fr1_rpy the
// per-pair rotation error of the odometry correlates with |omega| * |delay_i - delay_j| at 0.69
// (translation 0.75; benchmarks/accuracy/depth_delay_analysis.py).
//
// Compensation: with the camera's motion known (from a first odometry pass), the pose of the depth
// image is C(t_depth) = C(t_colour) * Exp(delay * xi), xi the body twist (v, w) of the camera in
// its own (colour) frame per second. A keypoint's depth is looked up where its point appears in
// the depth image, and the point is brought back into the colour frame, keeping the keypoint's
// colour ray: two fixed-point iterations, each X_d = depth_from_colour * X_c, depth at
// project(X_d), X_c = the colour ray at the depth of colour_from_depth * X_d.
// Frames: camera frames (x right, y down, z forward), metres, seconds.
#pragma once

#include <optional>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/features/feature_set.h"

namespace recon {

// Body twist of a camera: linear velocity of its centre and angular velocity, both in its own frame.
struct CameraTwist {
  Eigen::Vector3d v_mps = Eigen::Vector3d::Zero();    // m/s
  Eigen::Vector3d w_radps = Eigen::Vector3d::Zero();  // rad/s
};

// Twist of every pose of a trajectory (world_from_cam at times t_s, increasing) by central
// differences over the neighbours joined by a measured step: link_ok[k] says whether poses k and
// k + 1 are joined by a measured step (not a bridged one; size = poses - 1). A pose with one
// measured neighbour gets the one-sided difference, with none: nullopt.
std::vector<std::optional<CameraTwist>> TwistsFromTrajectory(const std::vector<double>& t_s,
                                                             const std::vector<Rigid3d>& world_from_cam,
                                                             const std::vector<bool>& link_ok);

// depth_from_colour = Exp(delay * xi)^-1 (first order in the rotation's axis-angle and the
// translation). delay_s = depth timestamp - colour timestamp.
Rigid3d DepthFromColour(const CameraTwist& twist, double delay_s);

// Capture times of a frame relative to its timestamp (the colour image's, taken as the time of its
// centre row cy): the depth image's centre row at delay_s, and rolling-shutter readout times
// (top to bottom row) of the two images; 0 = global shutter.
struct DelayModel {
  double delay_s = 0.0;          // depth timestamp - colour timestamp, s
  double colour_readout_s = 0.0; // s
  double depth_readout_s = 0.0;  // s
};

// Recomputes depth_m and points_cam of the keypoints that have a depth (HasDepth): the keypoint
// is taken at its colour row's time, its depth looked up where the point appears in the depth
// image (at that image row's time), and the point is expressed in the camera at the frame time.
// A keypoint whose shifted position has no depth in the window loses its depth (depth 0, zero
// point). depth_m: CV_32FC1 metres of the frame's (colour-registered) depth image. Returns the
// number of keypoints resampled.
int ResampleDepthAtDelay(const cv::Mat& depth_m, const Intrinsics& intrinsics, const DepthWindowLookup& lookup,
                         const CameraTwist& twist, const DelayModel& model, FeatureSet* features);

}  // namespace recon
