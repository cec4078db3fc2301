// Depth pre-filtering shared by voxel and TSDF fusion: depth range and depth-discontinuity
// ("flying pixel") removal, and the depth noise model that weights observations.
//
// Depth images are CV_32FC1, metres along the optical axis, 0 = invalid.
// Thread safe (pure functions); OpenMP-parallel over rows, output independent of thread count.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "pipeline/core/camera.h"

namespace recon {

struct DepthFilterOptions {
  double min_depth_m = 0.3;       // pixels nearer than this are dropped, m
  double max_depth_m = 4.0;       // pixels farther than this are dropped, m
  double edge_jump_ratio = 0.04;  // drop a pixel if a valid neighbour's depth differs by more than this * z; 0 = off
  int edge_radius_px = 1;         // neighbourhood half-size for the edge test (1 = 8-neighbourhood), px

  // Throws ConfigError("...", key_prefix + "<field>") naming the violated constraint and value.
  void Check(const std::string& key_prefix = "depth_filter.") const;
};

struct DepthFilterStats {
  size_t valid_in = 0;       // pixels with depth > 0 on input
  size_t dropped_range = 0;  // outside [min_depth_m, max_depth_m]
  size_t dropped_edge = 0;   // at a depth discontinuity
  size_t kept() const { return valid_in - dropped_range - dropped_edge; }
};

// Returns a copy of depth_m with dropped pixels set to 0. The edge test compares a pixel with its
// in-range neighbours of the input (a far background pixel next to a near object is dropped as
// well as the near one: both sides of a jump are unreliable on a Kinect-like sensor).
// depth_m must be CV_32FC1 (RECON_CHECK). NaN and negative depths count as invalid.
cv::Mat FilterDepth(const cv::Mat& depth_m, const DepthFilterOptions& options, DepthFilterStats* stats = nullptr);

// The frame checks of VoxelMap::Integrate and TsdfVolume::Integrate: CV_8UC3 colour and CV_32FC1
// depth (m) of the intrinsics' size, fx and fy > 0; throws InputError("fusion input") otherwise.
void CheckFusionFrame(const cv::Mat& color_bgr, const cv::Mat& depth_m, const Intrinsics& k);

// Axial depth noise of a structured-light sensor (Nguyen, Izadi, Lovell 2012, Kinect v1):
// sigma(z) = sigma_base_m + sigma_quadratic_per_m * (z - z_ref_m)^2, m. Observation weight 1/sigma^2.
struct DepthNoiseModel {
  double sigma_base_m = 0.0012;           // noise at z_ref_m, m
  double sigma_quadratic_per_m = 0.0019;  // growth of sigma with (z - z_ref)^2, 1/m
  double z_ref_m = 0.4;                   // depth of minimum noise, m

  void Check(const std::string& key_prefix = "noise.") const;
  double SigmaM(double z_m) const {
    const double d = z_m - z_ref_m;
    return sigma_base_m + sigma_quadratic_per_m * d * d;
  }
  // 1/sigma^2 normalised so that a point at 1 m has weight 1 (keeps float sums well scaled).
  double Weight(double z_m) const {
    const double s1 = SigmaM(1.0), s = SigmaM(z_m);
    return (s1 * s1) / (s * s);
  }
};

}  // namespace recon
