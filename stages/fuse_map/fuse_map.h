// Stage fuse_map: 10_frames/ + a trajectory -> 60_map/.
//
// Inputs: the extracted frames (10_frames/frames.idx, colour PNG, depth EXR in metres, undistorted
// intrinsics) and camera-to-world poses (TUM text, seconds) chosen by `poses`:
//   refined    50_refined/trajectory.tum   (stage refine_bundle)
//   odometry   40_pairwise/trajectory.tum  (stage align_pairs)
//   reference  10_frames/reference.tum     (ground truth, when the source has it)
// Only a trajectory listed in its stage's manifest outputs, with the SHA-256 recorded there, is
// read (a file left by an older run is never used). Frames are matched to poses by timestamp
// (nearest within pose_max_dt_s); frames without a pose are skipped and counted.
// Frames are streamed: with threads > 1, threads - 1 background threads decode frames (at most
// 2 * (threads - 1) ahead, pipeline/core/ordered_prefetch.h) while the current frame is integrated;
// integration is one frame at a time in frame order (pipeline/fusion: VoxelMap, and TsdfVolume
// when mesh), then the frame is dropped. Memory grows with the map, not with the number of frames.
// Artifacts (in <workspace>/<session>/60_map/; world frame = the trajectory's, metres):
//   map.ply             binary PLY: fused voxel points x y z (m), normals, red green blue
//   mesh.ply            when mesh: TSDF marching-cubes mesh, vertex normals and colours
//   stats.yaml          frames fused / without pose / failed, voxels, points, triangles, map and
//                       TSDF memory bytes, peak RSS bytes, seconds per frame (load, integrate)
//   preview_top.png     when preview: the map seen from above (orthographic; "up" = minus the mean
//                       camera y axis), each pixel the highest point, in its colour
//   preview_camera.png  when preview: the map rendered through the first fused frame's
//                       intrinsics and pose (point splats, z-buffer)
//   manifest.yaml       written last
// Errors: a missing pose stage names its manifest (and suggests poses: odometry); an unreadable,
// unlisted or changed trajectory names the file; exit 3. A run removes this stage's own artifacts
// of an earlier run first, so a failed run leaves no map.ply.
// Determinism: integration order is frame order and the fusion library is thread-count
// independent, so map.ply and mesh.ply are byte-identical for any thread count.
#pragma once

#include <string>

#include "pipeline/config/options.h"
#include "pipeline/stage/stage.h"
#include "pipeline/fusion/depth_filter_options.h"
#include "pipeline/fusion/tsdf_options.h"
#include "pipeline/fusion/voxel_map_options.h"

namespace recon {

// Which trajectory places the frames.
enum class FusePoses : uint8_t {
  kRefined = 0,    // refine_bundle's
  kOdometry = 1,   // align_pairs' chained pairs
  kReference = 2,  // the source's ground truth (extract_frames)
};
inline Choices<FusePoses> FusePosesChoices() {
  return Choices<FusePoses>(
      {{"refined", FusePoses::kRefined}, {"odometry", FusePoses::kOdometry}, {"reference", FusePoses::kReference}});
}
inline std::string ToString(FusePoses p) { return FusePosesChoices().NameOf(p); }

struct FuseMapOptions {
  FusePoses poses = FusePoses::kRefined;
  double pose_max_dt_s = 0.02;       // s, frame/pose timestamp tolerance
  DepthFilterOptions depth_filter;   // depth range and edge filter (shared by voxel and tsdf)
  DepthNoiseModel noise;             // observation weights (shared by voxel and tsdf)
  VoxelFusionOptions voxel;          // its depth_filter / noise come from the two above
  bool mesh = false;                 // also fuse a TSDF and write mesh.ply
  TsdfOptions tsdf;                  // its depth_filter / noise come from the two above
  bool preview = true;               // write preview_top.png and preview_camera.png
  int preview_max_px = 1024;         // px, longer side of preview_top.png
  double preview_top_clip_m = 0.5;   // m, top view omits points this far above the highest camera
  double max_failed_fraction = 0.1;  // share of unreadable frames above which the stage fails
  void Check() const;

  // The library options with the shared sections filled in.
  VoxelFusionOptions VoxelOptions() const;
  TsdfOptions TsdfVolumeOptions() const;
};

template <class V> void Visit(V& v, FuseMapOptions& o) {
  v("poses", o.poses, "",
    "trajectory: refined (50_refined), odometry (40_pairwise), reference (10_frames ground truth)", FusePosesChoices());
  v("pose_max_dt_s", o.pose_max_dt_s, "s", "frame/pose timestamp tolerance", Positive());
  v.Section("depth_filter", o.depth_filter, "depth range and edge (flying pixel) filter, for voxel and tsdf");
  v.Section("noise", o.noise, "depth noise model sigma(z) = base + quadratic * (z - z_ref)^2 (weights)");
  v.Section("voxel", o.voxel, "voxel map: weighted mean point, colour and normal per voxel -> map.ply");
  v("mesh", o.mesh, "", "also fuse a TSDF and write mesh.ply (marching cubes)");
  v.Section("tsdf", o.tsdf, "TSDF volume for mesh.ply");
  v("preview", o.preview, "", "write preview_top.png and preview_camera.png");
  v("preview_max_px", o.preview_max_px, "px", "longer side of preview_top.png", Range(64, 8192));
  v("preview_top_clip_m", o.preview_top_clip_m, "m", "top view leaves out points this far above the highest camera",
    Min(0));
  v("max_failed_fraction", o.max_failed_fraction, "", "share of unreadable frames above which the stage fails",
    Range(0, 1));
}

FuseMapOptions FuseMapOptionsFromJob(const JobSpec& job);
const StageDef& FuseMapStage();

}  // namespace recon
