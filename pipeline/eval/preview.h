// Preview pictures of a fused map (fuse_map's preview_top.png and preview_camera.png): BGR 8-bit
// images of a world-frame point cloud (metres) with optional RGB colours and normals. Pure, thread
// safe.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/io/ply.h"

namespace recon {

// Orthographic view from above, the highest point per pixel; the camera path (cams: world_from_cam,
// in order) drawn on top in red. Pixel size at least voxel_m (m), longer side at most max_px;
// points more than clip_m above the highest camera are left out (ceilings). The pixel size (m)
// goes to *metres_per_px when given.
cv::Mat RenderTop(const PointCloud& cloud, const std::vector<Rigid3d>& cams, double voxel_m, int max_px, double clip_m,
                  double* metres_per_px = nullptr);

// A scale bar in the bottom-left corner of an image of metres_per_px (m) pixels: a 1/2/5 x 10^k m
// bar about a fifth of the width, white with a black outline, labelled. Images narrower than
// 80 px are left as they are.
void DrawScaleBar(cv::Mat& img, double metres_per_px);

// The map through the pinhole camera K at world_from_cam: each point a square splat about one
// voxel (voxel_m, m) wide, nearest wins; points whose normal faces away are culled.
cv::Mat RenderCamera(const PointCloud& cloud, const Intrinsics& K, const Rigid3d& world_from_cam, double voxel_m);

}  // namespace recon
