#include "pipeline/retrieval/loop_verification.h"

namespace recon {

LoopVerification VerifyPair(const PreparedFrame& source, const PreparedFrame& target, const FramePair& pair,
                            uint64_t pair_seed, const Intrinsics& intrinsics, const PointNoiseModel& noise,
                            const LoopVerificationOptions& options, const std::function<PairFrames()>& load_frames) {
  LoopVerification v;
  const PairMatch pm = MatchPair(source, target, options.matching, options.chain, pair_seed);
  v.matches = static_cast<int>(pm.matches.size());
  v.kept = static_cast<int>(pm.chain.kept.size());
  v.status = ToString(pm.chain.status);
  if (pm.chain.status != PairStatus::kOk || !pm.chain.has_transform) {
    v.reason = pm.chain.status != PairStatus::kOk ? v.status : "no_ransac_transform";
    return v;
  }
  // S over every match with depth on both sides, under the RANSAC transform (seed 004).
  std::vector<int> all(pm.matches.size());
  for (size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k);
  std::vector<Eigen::Vector3d> src_all, dst_all;
  KeptPointPairs(source, target, pm.matches, all, &src_all, &dst_all);
  // P = query (target) points, P' = candidate (source) points, candidate_from_query.
  v.score = ScoreCandidateTransform(dst_all, src_all, pm.chain.target_from_source.Inverse(), options.score);
  if (!v.score.accepted) {
    v.reason = "score_below_threshold";
    return v;
  }
  std::vector<Eigen::Vector3d> src, dst;
  KeptPointPairs(source, target, pm.matches, pm.chain.kept, &src, &dst, &v.kept_matches);
  const PairFrames frames = load_frames ? load_frames() : PairFrames{};
  v.edge = AlignCorrespondences(pair, src, dst, intrinsics, noise, options.alignment, frames.depth());
  if (!v.edge.ok) {
    v.reason = "alignment_" + v.edge.reason;
  } else if (v.edge.inliers < options.min_inliers) {
    v.reason = "too_few_fit_inliers";
  } else if (v.edge.inlier_rmse_m > options.max_inlier_rmse_m) {
    v.reason = "fit_rmse_too_high";
  } else {
    v.accepted = true;
    v.reason = "accepted";
  }
  return v;
}

}  // namespace recon
