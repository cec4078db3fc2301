// Point clouds for registration, built from depth images without PCL types (PCL stays inside
// registration/icp_pcl.cc).
//
// Frames: CloudFromDepth returns points in the camera frame of the depth image (x right, y down,
// z forward, metres). TransformCloud maps a cloud into another frame (e.g. world, for metascans).
// Normals are unit vectors oriented towards the sensor that observed them.
// Thread safe (pure functions). Lens distortion is ignored: depth images are expected to be
// undistorted and registered to the intrinsics given (as Frame::depth_m is).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"

namespace recon {

struct RegistrationCloud {
  std::vector<Eigen::Vector3d> points;   // metres
  std::vector<Eigen::Vector3d> normals;  // unit; empty, or one per point
  size_t size() const { return points.size(); }
  bool has_normals() const { return !normals.empty() && normals.size() == points.size(); }
};

struct DepthCloudOptions {
  int pixel_stride = 4;         // sample every n-th pixel in u and v; >= 1
  double voxel_size_m = 0.0;    // > 0: voxel-grid downsample (centroid per voxel) after sampling, m; 0 = off
  double min_depth_m = 0.1;     // ignore depth below this, m; >= 0
  double max_depth_m = 8.0;     // ignore depth above this, m; > min_depth_m
  bool compute_normals = true;  // estimate normals (points without a normal are dropped)
  int normal_radius_px = 3;     // normal: PCA of the (2r+1)^2 full-resolution window; >= 1
  double normal_max_depth_jump =
      0.05;  // window pixels deeper/shallower than this fraction of the centre depth are ignored; > 0
  int normal_min_neighbors = 6;  // minimum valid window pixels for a normal; >= 3
  // Throws ConfigError naming "cloud.<field>" and the value.
  void Check() const;
};

// depth_m: CV_32FC1 metres, 0 (or non-finite) = invalid; its size must equal the intrinsics'
// (throws InputError("depth image", ...) otherwise). Point order: row-major over the sampled
// pixels (before voxel filtering), deterministic.
RegistrationCloud CloudFromDepth(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                                 const DepthCloudOptions& options = {});

// Centroid (and renormalised mean normal) per voxel of edge voxel_size_m > 0; output sorted by
// voxel index, so it does not depend on the input order within a voxel.
RegistrationCloud VoxelDownsample(const RegistrationCloud& cloud, double voxel_size_m);

// Normals by PCA of the points within radius_m of each point (itself included; points with fewer
// than min_neighbours such points are dropped), oriented towards the origin (the sensor, for a cloud
// in its own frame). On a voxel-downsampled scan a support of a few voxels averages the range noise
// that small image windows leave in the normals (point-to-plane ICP slides along them).
// Deterministic (neighbours summed in index order); radius_m > 0, min_neighbours >= 3.
RegistrationCloud WithRadiusNormals(const RegistrationCloud& cloud, double radius_m, int min_neighbours);

// a_from_b applied to points and (rotated) normals.
RegistrationCloud TransformCloud(const RegistrationCloud& cloud_in_b, const Rigid3d& a_from_b);

// Concatenation; the result has normals only if every input has them.
RegistrationCloud MergeClouds(const std::vector<RegistrationCloud>& clouds);

template <class V> void Visit(V& v, DepthCloudOptions& o) {
  v("pixel_stride", o.pixel_stride, "px", "sample every n-th pixel", Min(1));
  v("voxel_size_m", o.voxel_size_m, "m", "voxel-grid downsampling after sampling (0 = off)", Min(0));
  v("min_depth_m", o.min_depth_m, "m", "ignore depth below", Min(0));
  v("max_depth_m", o.max_depth_m, "m", "ignore depth above", Positive());
  v("compute_normals", o.compute_normals, "", "estimate normals (needed by point_to_plane)");
  v("normal_radius_px", o.normal_radius_px, "px", "normal window radius", Min(1));
  v("normal_max_depth_jump", o.normal_max_depth_jump, "", "window pixels off by more than this share of z are ignored",
    Positive());
  v("normal_min_neighbors", o.normal_min_neighbors, "", "minimum valid window pixels for a normal", Min(3));
}

}  // namespace recon
