// Verification of one loop-closure candidate pair (refine_bundle, after place_recognition ranked
// it): descriptor matching and the filter chain with RANSAC (correspondence/pair_matcher.h), the
// place-recognition score S over every match with depth under the RANSAC transform
// (loop_score.h), then the pair's alignment fit (registration/pair_alignment.h), accepted when the
// fit keeps at least min_inliers points at an inlier RMSE of at most max_inlier_rmse_m (S alone
// accepts wrong RGB-D loops: seed 004's RANSAC gate and 3-degree cone are sized for laser scans).
//
// Frames: the pair (i, j) has i = the candidate (earlier keyframe, source) and j = the query
// (target); the edge's j_from_i maps candidate camera points into the query camera (metres).
// Pure and thread safe; errors throw as the functions it calls do.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/sensor.h"
#include "pipeline/correspondence/pair_matcher.h"
#include "pipeline/registration/pair_alignment.h"
#include "pipeline/retrieval/loop_score.h"

namespace recon {

struct LoopVerificationOptions {
  PairChainOptions pair_chain;      // matching and filter chain incl. RANSAC (the job's correspondence stage's)
  LoopScoreOptions score;           // S and its acceptance threshold
  PairAlignmentOptions alignment;   // the fit of a pair that passes S
  int min_inliers = 20;             // an accepted loop needs this many inliers of the fit
  double max_inlier_rmse_m = 0.02;  // m, and at most this inlier RMSE
};

struct LoopVerification {
  int matches = 0;     // matches after the ratio / mutual tests
  int kept = 0;        // kept by the filter chain
  std::string status;  // filter-chain status (PairStatus name)
  LoopScoreResult score;
  bool accepted = false;
  // "accepted", or why not: a filter-chain status, "no_ransac_transform", "score_below_threshold",
  // "alignment_<reason>", "too_few_fit_inliers", "fit_rmse_too_high".
  std::string reason;
  PairEdge edge;                    // the alignment fit (when S passed)
  std::vector<Match> kept_matches;  // the kept matches with depth on both sides (the fit's points)
};

// load_frames gives the pair's depth images when alignment refines by ICP (called only after S
// passed); may be empty otherwise.
LoopVerification VerifyPair(const PreparedFrame& source, const PreparedFrame& target, const FramePair& pair,
                            uint64_t pair_seed, const Intrinsics& intrinsics, const PointNoiseModel& noise,
                            const LoopVerificationOptions& options,
                            const std::function<PairFrames()>& load_frames = {});

}  // namespace recon
