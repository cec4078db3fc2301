#include "pipeline/correspondence/pair_matcher.h"

#include <algorithm>
#include <chrono>
#include <limits>

#include "pipeline/config/options.h"
#include "pipeline/correspondence/curvature.h"

namespace recon {

void PairChainOptions::Check() const {
  CheckUnder("matching.", [&] { matching.Check(); });
  CheckUnder("filters.", [&] { filters.Check(); });
}

bool ChainNeedsCurvature(const FilterChainOptions& chain) {
  return std::find(chain.steps.begin(), chain.steps.end(), "curvature") != chain.steps.end();
}

PreparedFrame PrepareFrame(FeatureSet features, const cv::Mat& depth_m, const Intrinsics& intrinsics,
                           const FilterChainOptions& chain) {
  PreparedFrame d;
  d.features = std::move(features);
  const size_t n = d.features.size();
  d.keypoints.image_width = intrinsics.width;
  d.keypoints.pixels.resize(n);
  d.keypoints.points.resize(n);
  d.laplacian.resize(n);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (size_t k = 0; k < n; ++k) {
    d.keypoints.pixels[k] = Eigen::Vector2f(d.features.keypoints[k].x, d.features.keypoints[k].y);
    d.keypoints.points[k] =
        d.features.HasDepth(k) ? d.features.points_cam[k].cast<double>() : Eigen::Vector3d(nan, nan, nan);
    d.laplacian[k] = d.features.keypoints[k].laplacian_sign;
  }
  if (ChainNeedsCurvature(chain))
    d.keypoints.curvatures = ComputeKeypointCurvatures(depth_m, intrinsics, d.keypoints.pixels, chain.curvature);
  return d;
}

PairMatch MatchPair(const PreparedFrame& s, const PreparedFrame& t, const MatchOptions& matching,
                    const FilterChainOptions& chain, uint64_t pair_seed) {
  PairMatch r;
  const auto t0 = std::chrono::steady_clock::now();
  r.matches = MatchDescriptors(s.features.descriptors, t.features.descriptors, s.laplacian, t.laplacian, matching,
                               &r.match_stats);
  r.match_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  r.chain = ApplyFilterChain(chain, r.matches, s.keypoints, t.keypoints, pair_seed);
  return r;
}

void KeptPointPairs(const PreparedFrame& s, const PreparedFrame& t, const std::vector<Match>& matches,
                    const std::vector<int>& kept, std::vector<Eigen::Vector3d>* src, std::vector<Eigen::Vector3d>* dst,
                    std::vector<Match>* kept_matches) {
  src->clear();
  dst->clear();
  if (kept_matches) kept_matches->clear();
  for (int k : kept) {
    const Match& m = matches[k];
    const Eigen::Vector3d& a = s.keypoints.points[m.s];
    const Eigen::Vector3d& b = t.keypoints.points[m.t];
    if (!a.allFinite() || !b.allFinite()) continue;
    src->push_back(a);
    dst->push_back(b);
    if (kept_matches) kept_matches->push_back(m);
  }
}

}  // namespace recon
