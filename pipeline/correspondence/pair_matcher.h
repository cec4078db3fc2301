// One frame pair from cached features to filtered correspondences: what filter_correspondences
// does per odometry pair and refine_bundle does per loop candidate (one piece of code for both).
//
//   PreparedFrame f = PrepareFrame(features, depth, intrinsics, chain options);   // once per frame
//   PairMatch m = MatchPair(source, target, match options, chain options, pair seed);
//
// PrepareFrame turns a frame's FeatureSet into the per-keypoint inputs of the filter chain
// (filter_chain.h FrameKeypoints): pixels (px), camera-frame points (m; NaN without depth) from the
// features' own depth, Laplacian signs, and curvatures from the depth image when the chain has a
// "curvature" step (depth_m may be empty otherwise). MatchPair runs descriptor matching
// (matching.h) and then ApplyFilterChain. Both are pure and thread safe; errors throw as the
// functions they call do (InputError for inconsistent inputs).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/correspondence/filter_chain.h"
#include "pipeline/correspondence/matching.h"
#include "pipeline/features/feature_set.h"

namespace recon {

struct PreparedFrame {
  FeatureSet features;
  FrameKeypoints keypoints;
  std::vector<int8_t> laplacian;  // per keypoint, SURF sign of the Laplacian (0 = none)
};

bool ChainNeedsCurvature(const FilterChainOptions& chain);

// depth_m: the frame's CV_32FC1 depth in metres, needed only when ChainNeedsCurvature(chain).
PreparedFrame PrepareFrame(FeatureSet features, const cv::Mat& depth_m, const Intrinsics& intrinsics,
                           const FilterChainOptions& chain);

struct PairMatch {
  std::vector<Match> matches;  // all matches after the ratio / mutual tests
  FilterChainResult chain;     // reason per match, kept set, per-step counts, RANSAC transform
  MatchStats match_stats;
  double match_us = 0;  // wall time of the matching alone, microseconds
};

PairMatch MatchPair(const PreparedFrame& source, const PreparedFrame& target, const MatchOptions& matching,
                    const FilterChainOptions& chain, uint64_t pair_seed);

// Matching and filter chain of a pair, as one option set: the `matching` and `filters` sections of
// stages.filter_correspondences, which refine_bundle's loop verification reuses (field table in
// pair_matcher_options.h).
struct PairChainOptions {
  MatchOptions matching;
  FilterChainOptions filters;
  void Check() const;  // ConfigError keys "matching.<key>", "filters.<key>"
};
inline PairMatch MatchPair(const PreparedFrame& source, const PreparedFrame& target, const PairChainOptions& options,
                           uint64_t pair_seed) {
  return MatchPair(source, target, options.matching, options.filters, pair_seed);
}

// The kept matches as 3-D point pairs (source camera frame, target camera frame; metres), skipping
// matches without depth on either side. kept_matches (optional) receives the match of each pair.
void KeptPointPairs(const PreparedFrame& source, const PreparedFrame& target, const std::vector<Match>& matches,
                    const std::vector<int>& kept, std::vector<Eigen::Vector3d>* src, std::vector<Eigen::Vector3d>* dst,
                    std::vector<Match>* kept_matches = nullptr);

}  // namespace recon
