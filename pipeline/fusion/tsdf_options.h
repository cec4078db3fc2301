// Field table of TsdfOptions (tsdf.h; config/options.h Visit convention). Its depth_filter and
// noise are not listed: fuse_map binds them once for voxel map and TSDF.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/fusion/tsdf.h"

namespace recon {

template <class V> void Visit(V& v, TsdfOptions& o) {
  v("voxel_size_m", o.voxel_size_m, "m", "TSDF voxel edge length", Range(0.0005, 1));
  v("truncation_m", o.truncation_m, "m", "truncation distance (2-100 voxels)", Positive());
  v("depth_weighting", o.depth_weighting, "", "weigh observations by the noise model (else 1)");
  v("behind_full_weight_m", o.behind_full_weight_m, "m", "full weight up to this far behind the surface", Min(0));
  v("behind_full_weight_sigmas", o.behind_full_weight_sigmas, "sigmas",
    "full weight at least this many depth-noise sigmas behind the surface (0 = behind_full_weight_m alone)", Min(0));
  v("max_behind_m", o.max_behind_m, "m", "voxels farther behind the surface are not updated", Positive());
  v("max_weight", o.max_weight, "", "cap of the accumulated weight per voxel (0 = none)", Min(0));
  v("min_weight", o.min_weight, "", "voxels with less weight count as unobserved", Positive());
}

}  // namespace recon
