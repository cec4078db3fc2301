// What a session's RGB-D sensor is beyond its intrinsics: image capture timing and the noise of a
// keypoint's back-projected 3-D point. Declared per session in the job (sensor_timing,
// sensor_noise), recorded in the frame index by extract_frames, used by align_pairs and
// refine_bundle (registration/capture_timing.h, registration/anisotropic_fit.h).
// Camera frame: x right, y down, z forward; metres, seconds, pixels.
#pragma once

#include <Eigen/Core>
#include <string>

#include "pipeline/core/camera.h"

namespace recon {

// Rolling-shutter readout time of each image (first to last row; the image's timestamp is taken
// as the time of its centre row). 0 = global shutter.
struct SensorTiming {
  double colour_readout_s = 0.0;  // s, >= 0
  double depth_readout_s = 0.0;   // s, >= 0
};

// Noise of a keypoint's 3-D point X = z K^-1 (u, v, 1): its pixel (sigma_px in u and v) and its
// depth (sigma_z(z) = max(depth_sigma_min_m, depth_sigma_coeff_per_m * z^2)). The default is the
// Kinect v1's random depth error (Khoshelham & Elberink 2012: 1.425e-3 z^2).
struct PointNoiseModel {
  double pixel_sigma_px = 1.0;                // keypoint position noise, px; > 0
  double depth_sigma_coeff_per_m = 1.425e-3;  // depth sigma = coeff * z^2, 1/m; >= 0
  double depth_sigma_min_m = 1e-3;            // floor of the depth sigma, m; > 0
  // Throws ConfigError naming "<prefix><field>".
  void Check(const std::string& prefix = "sensor_noise.") const;
  // First-order covariance of the camera-frame point X (X.z() > 0), m^2:
  //   J diag(sigma_px^2, sigma_px^2, sigma_z^2) J^T,  J = d X / d(u, v, z).
  Eigen::Matrix3d Covariance(const Eigen::Vector3d& X, const Intrinsics& k) const;
  // Covariance of the residual of a correspondence under a motion T = (R, t): src in camera i,
  // dst in camera j, residual T src - dst (or its negative): R C(src) R^T + C(dst), m^2.
  Eigen::Matrix3d ResidualCovariance(const Eigen::Vector3d& src, const Eigen::Vector3d& dst, const Eigen::Matrix3d& R,
                                     const Intrinsics& k) const;
};

}  // namespace recon
