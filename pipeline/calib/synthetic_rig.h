// A synthetic camera + multi-beam laser rig with exact ground truth, for calibration tests and
// benchmarks: each frame is a scene of flat boards facing the sensor (constant grey values, at
// 3-15 m) in front of a wall, seen by a pinhole camera (2x2 supersampled, so edges are sub-pixel
// exact) and by a spinning laser with `rings` beams (laser frame x forward, y left, z up; organised
// scan rows = beams, highest first, columns = azimuth from +azimuth_half_deg decreasing).
// `vertical_only`: boards taller than the view (a scene that leaves the vertical direction free).
// `reflectance`: the scan carries an intensity per point (see SyntheticRigOptions).
// Deterministic in (seed, frame).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>

#include "pipeline/core/camera.h"
#include "pipeline/sources/laser_scan.h"

namespace recon {

struct SyntheticRigOptions {
  Intrinsics camera;  // pinhole (no distortion)
  int rings = 64;     // beams
  double elevation_min_deg = -15, elevation_max_deg = 15;
  double azimuth_half_deg = 50;  // scan covers [-half, +half] about +x
  double azimuth_step_deg = 0.2;
  double wall_distance_m = 25;  // background wall (plane x = this)
  int boards = 14;
  bool vertical_only = false;
  double range_sigma_m = 0;  // Gaussian range noise
  // Fill scan.intensity with each surface's reflectance: a fixed function of its grey value that is not
  // monotone (as with real materials), so only a statistical dependence links the two. Off: no intensity.
  bool reflectance = false;
  uint64_t seed = 7;
};

struct SyntheticRigFrame {
  cv::Mat grey;    // CV_8UC1
  LaserScan scan;  // organised, laser frame
};

// camera_from_lidar: the rig's true extrinsic (p_cam = T p_lidar).
SyntheticRigFrame RenderSyntheticRigFrame(const SyntheticRigOptions& o, const Eigen::Matrix4d& camera_from_lidar,
                                          int frame);

// A typical forward-looking mount: lidar x forward -> camera z, y left -> camera -x, z up -> camera -y.
Eigen::Matrix4d ForwardCameraFromLidar();

// The rig of the calibration tests and benchmark: a VGA camera (640x480, f = 500 px, centred) with
// the given range noise, and its true extrinsic, the forward mount turned by (1, -2, 0.5) deg
// (PerturbExtrinsic) and moved to (0.12, -0.25, -0.08) m.
SyntheticRigOptions VgaSyntheticRig(double range_sigma_m);
Eigen::Matrix4d SyntheticRigTruth();

}  // namespace recon
