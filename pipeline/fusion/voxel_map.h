// Voxel fusion: streams posed RGB-D frames into a hashed voxel grid that keeps, per occupied voxel,
// the weighted mean of the points that fell into it (position, colour, normal).
//
// Frames: colour CV_8UC3 BGR, depth CV_32FC1 metres along the optical axis (0 = invalid), both of
// intrinsics.width x intrinsics.height and registered (same pinhole; distortion coefficients are
// ignored: pass undistorted images). world_from_cam maps camera-frame points (x right, y down,
// z forward) into the world frame of the output.
// Weights: each pixel's observation weighs 1/sigma(z)^2 (DepthNoiseModel, sigma growing with z^2).
// Normals: from the depth image (cross product of central differences over normal_radius_px),
// oriented towards the camera, averaged in the voxel with the same weights.
//
// Memory grows with the number of occupied voxels, not with the number of frames
// (MemoryBytes() reports it). Voxel keys are 21-bit signed integers per axis: points farther than
// 2^20 voxels from the world origin are skipped and counted as out_of_range.
//
// Determinism: the voxel hash is split into a fixed number of shards by key; per frame, pixel
// contributions are computed in parallel into per-pixel slots, then each shard integrates its
// pixels serially in pixel order (shards in parallel). Output is sorted by voxel key. So every
// result is bit-identical for any OpenMP thread count.
// Thread safety: a VoxelMap is not safe for concurrent Integrate calls; const members may be
// called concurrently. Bad frames (types, sizes) throw recon::InputError("fusion input", reason).
#pragma once

#include <opencv2/core.hpp>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/fusion/depth_filter.h"
#include "pipeline/io/ply.h"

namespace recon {

// Statistical outlier removal on the fused points: for each point, the mean distance to its k
// nearest fused neighbours (searched in the voxel hash within search_radius_voxels rings); points
// whose mean distance exceeds mean + std_ratio * std over all points are removed. A point with no
// neighbour in the search window counts as (search_radius_voxels + 1) voxels away.
struct OutlierRemovalOptions {
  bool enabled = false;          // run the filter in ExtractPoints
  int k_neighbours = 8;          // neighbours per point
  double std_ratio = 2.0;        // threshold in standard deviations above the mean
  int search_radius_voxels = 2;  // neighbour search window half-size, voxels (2 = 5x5x5)

  void Check(const std::string& key_prefix = "outlier_removal.") const;
};

struct VoxelFusionOptions {
  double voxel_size_m = 0.01;       // edge length of a voxel, m
  DepthFilterOptions depth_filter;  // depth range and discontinuity filter
  DepthNoiseModel noise;            // observation weights 1/sigma(z)^2
  int normal_radius_px = 2;         // pixel offset of the central differences for normals, px
  int pixel_stride = 1;             // use every n-th pixel in u and v (1 = all)
  uint32_t min_observations = 1;    // voxels observed by fewer pixels are not output
  // Depth noise larger than the voxel spreads one surface over several voxel layers. When > 0,
  // ExtractPoints projects every fused point onto the plane fitted (weighted, smooth kernel) to
  // the fused points within this radius where they form a surface patch (allowing for the depth
  // noise of the voxels' pixels), then merges the points that land in one voxel
  // (ProjectOntoLocalPlanes). 0 = off (raw voxel means), m.
  double surface_projection_radius_m = 0.06;
  OutlierRemovalOptions outlier_removal;

  void Check() const;
};

struct VoxelIntegrateStats {
  DepthFilterStats filter;       // depth filtering of this frame
  size_t points_integrated = 0;  // pixels added to the map
  size_t out_of_range = 0;       // points outside the voxel key range
  size_t new_voxels = 0;         // voxels created by this frame
};

class VoxelMap {
 public:
  explicit VoxelMap(const VoxelFusionOptions& options = {});  // calls options.Check()
  ~VoxelMap();
  VoxelMap(VoxelMap&&) noexcept;
  VoxelMap& operator=(VoxelMap&&) noexcept;

  // Adds one frame. Throws InputError on mismatched types or sizes.
  VoxelIntegrateStats Integrate(const cv::Mat& color_bgr, const cv::Mat& depth_m, const Intrinsics& intrinsics,
                                const Rigid3d& world_from_cam);

  // Fused points sorted by voxel key: mean position (m, world), normalised mean normal (zero if
  // no pixel had one), mean colour (RGB). Applies min_observations, then the surface projection
  // (surface_projection_radius_m > 0) and, when enabled, outlier removal.
  PointCloud ExtractPoints() const;

  size_t NumVoxels() const;
  size_t NumFrames() const { return num_frames_; }
  // Bytes held by the map (hash tables incl. empty slots, per-frame scratch buffers).
  size_t MemoryBytes() const;
  const VoxelFusionOptions& options() const { return options_; }

 private:
  struct Impl;
  VoxelFusionOptions options_;
  size_t num_frames_ = 0;
  std::unique_ptr<Impl> impl_;
};

// Moving-least-squares style thinning: each point is projected onto the plane of its neighbours
// within radius_m (weights[i] * (1 - d^2/r^2)^2), its normal becomes the plane normal (oriented
// like the input normal); then points falling into one voxel of voxel_size_m are merged (weighted
// means). A point is left where it is when it has fewer than 6 neighbours or the neighbourhood is
// no surface patch (edges, corners): the smallest covariance eigenvalue, less the spread the depth
// noise gives the voxel means (the neighbours' mean pixel noise variance noise_var_m2, same
// weights, m^2, minus the within-voxel variance voxel_size_m^2 / 12), exceeds 10 % of the sum of
// eigenvalues so reduced. Without that allowance, depth noise comparable to the radius (Kinect at 3 m and beyond)
// would make flat walls fail the test and keep their raw, noisy points. Output sorted by voxel key.
// cloud must have normals and colours; weights and noise_var_m2 have cloud.size() entries.
// Deterministic, OpenMP-parallel.
PointCloud ProjectOntoLocalPlanes(const PointCloud& cloud, const std::vector<float>& weights,
                                  const std::vector<float>& noise_var_m2, double radius_m, double voxel_size_m);

// Statistical outlier removal on any point cloud using a voxel hash of cell size cell_m for the
// neighbour search (the cloud's own points; k nearest within search_radius_voxels cells).
// Returns the indices of the kept points in increasing order. Deterministic, OpenMP-parallel.
std::vector<size_t> StatisticalOutlierInliers(const std::vector<Eigen::Vector3f>& points, double cell_m,
                                              const OutlierRemovalOptions& options);

// A voxel map of bare points (laser scans, which are no pinhole images for Integrate): the mean of
// the world points (m) in each voxel of edge voxel_size_m > 0 seen min_observations times or more,
// grey, no normal; sorted by voxel (x, then y, then z index), so independent of the input order
// within a voxel only up to float summation (give the points in a fixed order).
PointCloud VoxelMeanPoints(const std::vector<Eigen::Vector3f>& world_points, double voxel_size_m,
                           int min_observations = 1);

}  // namespace recon
