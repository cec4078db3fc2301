// TSDF fusion on hashed voxel blocks (KinectFusion integration on a voxel-hashing grid) and
// marching-cubes mesh extraction.
//
// Grid: voxels of voxel_size_m, grouped into blocks of 8^3 voxels allocated on demand. Voxel
// (i, j, k) has its centre at ((i, j, k) + 0.5) * voxel_size_m in the world frame. Each voxel keeps a
// truncated signed distance in [-1, 1] (units of truncation_m; > 0 in front of the surface, in
// free space), its accumulated weight and mean colour.
// Integration (projective): for each frame only the blocks touched by the band from truncation_m
// in front of to max_behind_m behind a measured depth (along each pixel's ray) are allocated and
// updated; a voxel takes the depth of the pixel its centre projects to (nearest pixel),
// sdf = (depth - z_voxel) * |ray| / z (distance along the ray), tsdf = min(1, sdf / truncation_m).
// Voxels more than max_behind_m behind the surface are not updated; behind the surface the weight
// falls off linearly beyond max(behind_full_weight_m, behind_full_weight_sigmas * sigma(depth)).
// Weights: 1/sigma(depth)^2 near the surface
// (depth_weighting), 1/sigma(z_voxel)^2 for free-space voxels (sdf >= truncation_m).
// Frames as in voxel_map.h: colour CV_8UC3 BGR, depth CV_32FC1 metres (0 = invalid), undistorted,
// world_from_cam camera-to-world.
//
// Extraction: marching cubes over the cubes between voxel centres, across block borders; a cube
// is used only when all 8 corners are observed (weight >= min_weight). The case table is built
// from per-face rules (each face of a cube is triangulated from its own 4 signs only), so
// neighbouring cubes always agree on their shared face: vertices are welded on grid edges and
// the mesh of a closed, fully observed surface is closed (every edge shared by 2 triangles).
// Normals point to free space (positive tsdf); triangles are counter-clockwise seen from there.
//
// Determinism: integration is parallel over blocks (each block updated by one thread from the
// frame alone); extraction is parallel over blocks sorted by key with a serial merge in that order.
// Output is bit-identical for any OpenMP thread count.
// Thread safety: not safe for concurrent Integrate; const members may run concurrently.
// Bad frames throw recon::InputError("fusion input", reason).
#pragma once

#include <opencv2/core.hpp>
#include <cstdint>
#include <memory>
#include <string>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/fusion/depth_filter.h"
#include "pipeline/io/ply.h"

namespace recon {

struct TsdfOptions {
  double voxel_size_m = 0.01;       // voxel edge length, m
  double truncation_m = 0.04;       // truncation distance, m (>= 2 voxels so cubes at the surface are observed)
  DepthFilterOptions depth_filter;  // depth range and discontinuity filter
  bool depth_weighting = true;      // weigh observations by noise.Weight(z) (1/sigma^2, 1 at 1 m) instead of 1
  DepthNoiseModel noise;            // weights (when depth_weighting) and behind_full_weight_sigmas
  // Behind the measured surface the observation weight falls linearly from 1 at
  // -behind_full_weight_m to 0 at -max_behind_m (voxblox-style drop-off; voxels farther behind
  // are not updated). A view sees such voxels only "through" a surface, so this keeps views of one
  // face from pushing the surface outwards at edges and corners seen by fewer views.
  double behind_full_weight_m = 0.0;  // m, >= 0
  // The full-weight zone reaches at least this many depth-noise sigmas (noise model at the
  // measured depth, along the ray) behind the measurement: a fixed drop-off down-weights the
  // measurements that fell short of the surface more than those that overshot it, which biases the
  // surface away from the camera by ~sigma^2 / (2 max_behind_m) where sigma is not << max_behind_m.
  double behind_full_weight_sigmas = 3.0;  // >= 0; 0 = behind_full_weight_m alone
  double max_behind_m = 0.04;              // m, in (0, truncation_m]; values above truncation_m act as truncation_m
  double max_weight = 0.0;                 // cap of the accumulated weight per voxel; 0 = no cap
  double min_weight = 1e-6;                // voxels with less weight count as unobserved in extraction

  void Check() const;
};

struct TsdfIntegrateStats {
  DepthFilterStats filter;
  size_t blocks_touched = 0;    // blocks updated by this frame
  size_t blocks_allocated = 0;  // of which new
  size_t out_of_range = 0;      // pixels whose band left the key range
};

class TsdfVolume {
 public:
  static constexpr int kBlockSide = 8;  // voxels per block edge

  explicit TsdfVolume(const TsdfOptions& options = {});  // calls options.Check()
  ~TsdfVolume();
  TsdfVolume(TsdfVolume&&) noexcept;
  TsdfVolume& operator=(TsdfVolume&&) noexcept;

  TsdfIntegrateStats Integrate(const cv::Mat& color_bgr, const cv::Mat& depth_m, const Intrinsics& intrinsics,
                               const Rigid3d& world_from_cam);

  // Marching-cubes mesh: welded vertices (world, m), area-weighted unit normals, colours
  // interpolated from the voxels (RGB), triangles. Vertices and triangles in block-key order.
  TriangleMesh ExtractMesh() const;
  // Zero-crossing vertices only, as a cloud (same positions, normals, colours as the mesh).
  PointCloud ExtractPoints() const;

  // Trilinear tsdf (metres, i.e. tsdf * truncation) at a world point; false if any of the 8
  // surrounding voxels is unobserved. For tests and diagnostics.
  bool SignedDistanceAt(const Eigen::Vector3d& p_world, double* sdf_m) const;

  size_t NumBlocks() const;
  size_t NumFrames() const { return num_frames_; }
  size_t MemoryBytes() const;  // blocks + hash table + per-frame scratch
  const TsdfOptions& options() const { return options_; }

 private:
  struct Impl;
  TsdfOptions options_;
  size_t num_frames_ = 0;
  std::unique_ptr<Impl> impl_;
};

}  // namespace recon
