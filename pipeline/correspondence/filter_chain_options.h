// Field table of FilterChainOptions (filter_chain.h; config/options.h Visit convention).
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/correspondence/filter_chain.h"
#include "pipeline/correspondence/filters_options.h"
#include "pipeline/correspondence/ransac_options.h"

namespace recon {

template <class V> void Visit(V& v, FilterChainOptions& o) {
  v("steps", o.steps, "", "filters in order: angle, lift, distance, rigid_distance, area, curvature, ransac");
  v.Section("angle", o.angle, "2-D angle filter (seed 000 eq. 1)");
  v.Section("lift", o.lift, "lift to 3-D with depth");
  v.Section("distance", o.distance, "3-D distance filter (seed 000 eq. 2)");
  v.Section("rigid_distance", o.rigid_distance, "rigid-invariant pairwise distance filter");
  v.Section("area", o.area, "triangle area filter");
  v.Section("curvature", o.curvature, "surface curvature filter");
  v.Section("ransac", o.ransac, "RANSAC with quadruples, GOODSAC, K-means (seed 004)");
  v("min_matches", o.min_matches, "matches", "fewer input matches: pair fails (too_few_matches)", Min(0));
  v("min_with_depth", o.min_with_depth, "matches", "fewer after lift: too_few_with_depth", Min(0));
  v("min_inliers", o.min_inliers, "matches", "fewer after a later step: too_few_inliers", Min(0));
}

}  // namespace recon
