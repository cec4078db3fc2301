// Ground-truth check of one pair's matches (filter_correspondences' quality.csv): with the true
// motion j_from_i (target camera <- source camera), a match with depth on both sides is a true
// inlier when j_from_i maps its source point within true_inlier_m (metres) of its target point.
// Counts how the filter chain treated the true and the false ones. Pure, thread safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/correspondence/filters.h"
#include "pipeline/correspondence/matching.h"

namespace recon {

struct PairQuality {
  bool evaluated = false;  // both frames had a reference pose
  int with_depth = 0, true_inliers = 0, kept_true = 0, kept_false = 0;
  int rejected_true[kNumRejectReasons] = {0}, rejected_false[kNumRejectReasons] = {0};  // by reason
};

// points_s / points_t: camera-frame points of the keypoints (m; NaN = no depth); reasons: one per
// match (the chain's verdict).
PairQuality EvaluatePairQuality(const std::vector<Eigen::Vector3d>& points_s,
                                const std::vector<Eigen::Vector3d>& points_t, const std::vector<Match>& matches,
                                const std::vector<RejectReason>& reasons, const Rigid3d& j_from_i,
                                double true_inlier_m);

// Sums of PairQuality over the evaluated pairs.
struct QualityTotals {
  int64_t pairs = 0, true_inliers = 0, kept_true = 0, kept_false = 0;
  int64_t rejected_true[kNumRejectReasons] = {0}, rejected_false[kNumRejectReasons] = {0};
  void Add(const PairQuality& q);
  double Precision() const;  // kept_true / kept (0 when nothing kept)
  double Recall() const;     // kept_true / true_inliers (0 without true inliers)
};

}  // namespace recon
