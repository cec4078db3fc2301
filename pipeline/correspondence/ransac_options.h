// Field table of RansacOptions (ransac.h; config/options.h Visit convention).
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/correspondence/ransac.h"

namespace recon {

template <class V> void Visit(V& v, RansacOptions& o) {
  v("method", o.method, "", "paper_goodsac (seed 004 quadruples) or adaptive (3-point)",
    Choices<RansacMethod>({{"paper_goodsac", RansacMethod::kPaperGoodsac}, {"adaptive", RansacMethod::kAdaptive}}));
  v("inlier_threshold_m", o.inlier_threshold_m, "m", "inlier distance", Positive());
  v("p_good", o.p_good, "", "probability a correspondence is good (L = log p_fail / log(1 - p_good^4))",
    Range(1e-6, 0.999999));
  v("p_fail", o.p_fail, "", "accepted failure probability", Range(1e-12, 0.999999));
  v("goodsac_candidates", o.goodsac_candidates, "", "candidate quadruples from the inlier set", Min(1));
  v("goodsac_max_kept", o.goodsac_max_kept, "", "cluster until fewer candidates remain", Min(2));
  v("goodsac_min_spread_m", o.goodsac_min_spread_m, "m", "minimum source distance inside a sample", Min(0));
  v("kmeans_rotation_scale_m", o.kmeans_rotation_scale_m, "m/rad", "rotation weight in the K-means feature",
    Positive());
  v("confidence", o.confidence, "", "adaptive: confidence", Range(1e-6, 0.999999999));
  v("min_iterations", o.min_iterations, "", "adaptive: minimum samples", Min(1));
  v("max_iterations", o.max_iterations, "", "adaptive: maximum samples", Min(1));
  v("refine", o.refine, "", "robust refit loop on the inliers");
  v("refine_iterations", o.refine_iterations, "", "refits", Min(1));
  v("refine_sigma_factor", o.refine_sigma_factor, "", "gate of the refits in robust sigmas", Positive());
  v("refine_min_threshold_m", o.refine_min_threshold_m, "m", "smallest refit gate", Positive());
  v("residual_scale", o.residual_scale, "", "noise scale of the gates",
    Choices<ResidualScale>({{"none", ResidualScale::kNone}, {"depth_squared", ResidualScale::kDepthSquared}}));
  v("kept_sigma_factor", o.kept_sigma_factor, "", "tight gate of the kept set (0 = paper threshold)", Min(0));
  v("kept_max_residual_m", o.kept_max_residual_m, "m",
    "kept set: at most this residual to the final transform (0 = no cap)", Min(0));
  v("weighted_refit", o.weighted_refit, "", "final refits weighted by the inverse noise variance 1 / s_i^2");
}

}  // namespace recon
