// Field table of MatchOptions (config/options.h Visit convention): keys, units, limits.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/correspondence/matching.h"

namespace recon {

template <class V> void Visit(V& v, MatchOptions& o) {
  // (0, 1]: the field is a float, and float(1e-6) < 1e-6, so a small closed minimum refused itself.
  v("ratio", o.ratio, "", "Lowe ratio test (1 = off)", [] {
    Limits l = Range(0, 1);
    l.min_open = true;
    return l;
  }());
  v("mutual", o.mutual, "", "keep only mutual best matches");
  v("method", o.method, "", "nearest-neighbour search",
    Choices<MatchMethod>({{"brute", MatchMethod::kBruteForce}, {"kdtree", MatchMethod::kKdTree}}));
  v("use_laplacian", o.use_laplacian, "", "match only keypoints with the same Laplacian sign (SURF)");
  v("max_distance", o.max_distance, "", "reject best matches farther than this (0 = no limit)", Min(0));
  v("kdtree_trees", o.kdtree_trees, "", "randomised k-d trees", Min(1));
  v("kdtree_checks", o.kdtree_checks, "", "leaves visited per query", Min(1));
}

}  // namespace recon
