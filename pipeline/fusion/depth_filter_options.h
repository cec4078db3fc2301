// Field tables of DepthFilterOptions and DepthNoiseModel (depth_filter.h; config/options.h Visit
// convention).
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/fusion/depth_filter.h"

namespace recon {

template <class V> void Visit(V& v, DepthFilterOptions& o) {
  v("min_depth_m", o.min_depth_m, "m", "depth below this is ignored", Min(0));
  v("max_depth_m", o.max_depth_m, "m", "depth above this is ignored", Positive());
  v("edge_jump_ratio", o.edge_jump_ratio, "", "drop pixels next to a depth jump larger than this * z (0 = off)",
    Min(0));
  v("edge_radius_px", o.edge_radius_px, "px", "neighbourhood half-size of the edge test", Range(1, 5));
}
template <class V> void Visit(V& v, DepthNoiseModel& o) {
  v("sigma_base_m", o.sigma_base_m, "m", "axial depth noise at z_ref_m", Positive());
  v("sigma_quadratic_per_m", o.sigma_quadratic_per_m, "1/m", "growth of the noise with (z - z_ref)^2", Min(0));
  v("z_ref_m", o.z_ref_m, "m", "depth of least noise", Min(0));
}

}  // namespace recon
