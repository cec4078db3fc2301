#include "pipeline/correspondence/pair_quality.h"

namespace recon {

PairQuality EvaluatePairQuality(const std::vector<Eigen::Vector3d>& points_s,
                                const std::vector<Eigen::Vector3d>& points_t, const std::vector<Match>& matches,
                                const std::vector<RejectReason>& reasons, const Rigid3d& j_from_i,
                                double true_inlier_m) {
  PairQuality q;
  q.evaluated = true;
  for (size_t k = 0; k < matches.size(); ++k) {
    const Eigen::Vector3d& a = points_s[matches[k].s];
    const Eigen::Vector3d& b = points_t[matches[k].t];
    if (!a.allFinite() || !b.allFinite()) continue;
    ++q.with_depth;
    const bool truth = (j_from_i * a - b).norm() <= true_inlier_m;
    q.true_inliers += truth;
    const RejectReason why = reasons[k];
    if (why == RejectReason::kKept) {
      (truth ? q.kept_true : q.kept_false)++;
    } else {
      (truth ? q.rejected_true : q.rejected_false)[static_cast<int>(why)]++;
    }
  }
  return q;
}

void QualityTotals::Add(const PairQuality& q) {
  ++pairs;
  true_inliers += q.true_inliers;
  kept_true += q.kept_true;
  kept_false += q.kept_false;
  for (int k = 0; k < kNumRejectReasons; ++k) {
    rejected_true[k] += q.rejected_true[k];
    rejected_false[k] += q.rejected_false[k];
  }
}

double QualityTotals::Precision() const {
  return kept_true + kept_false ? double(kept_true) / (kept_true + kept_false) : 0.0;
}

double QualityTotals::Recall() const { return true_inliers ? double(kept_true) / true_inliers : 0.0; }

}  // namespace recon
