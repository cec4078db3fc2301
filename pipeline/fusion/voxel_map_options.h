// Field table of VoxelFusionOptions (voxel_map.h; config/options.h Visit convention). Its
// depth_filter and noise are not listed: fuse_map binds them once for voxel map and TSDF.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/fusion/voxel_map.h"

namespace recon {

template <class V> void Visit(V& v, OutlierRemovalOptions& o) {
  v("enabled", o.enabled, "", "remove statistical outliers from the fused points");
  v("k_neighbours", o.k_neighbours, "", "neighbours per point", Range(1, 256));
  v("std_ratio", o.std_ratio, "", "remove points farther than mean + std_ratio * std", Positive());
  v("search_radius_voxels", o.search_radius_voxels, "voxels", "neighbour search half-size", Range(1, 5));
}
// VoxelFusionOptions without depth_filter and noise (FuseMapOptions shares those with the TSDF).
template <class V> void Visit(V& v, VoxelFusionOptions& o) {
  v("voxel_size_m", o.voxel_size_m, "m", "voxel edge length", Range(0.0005, 1));
  v("normal_radius_px", o.normal_radius_px, "px", "offset of the central differences for normals", Range(1, 10));
  v("pixel_stride", o.pixel_stride, "px", "use every n-th pixel in u and v", Range(1, 16));
  v("min_observations", o.min_observations, "pixels", "voxels seen by fewer pixels are not output", Min(1));
  v("surface_projection_radius_m", o.surface_projection_radius_m, "m",
    "project points onto local planes fitted within this radius (0 = off; else 1-20 voxels)", Min(0));
  v.Section("outlier_removal", o.outlier_removal, "statistical outlier removal on the fused points");
}
// TsdfOptions without depth_filter and noise.

}  // namespace recon
