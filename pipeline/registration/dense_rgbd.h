// Dense RGB-D alignment of one frame pair from an initial guess: OpenCV 4.6's
// cv::rgbd::RgbdICPOdometry (photometric term of Steinbruecker et al. 2011 plus point-to-plane ICP
// on the depth pyramid; library defaults, 4 pyramid levels, depth up to 4 m), used by align_pairs'
// hybrid step where the feature fit is weak or missing (stages/align_pairs).
// Frames: each frame's own camera; source = frame i, target = frame j; the result is j_from_i
// (p_j = T p_i), metres. Thread safe (one OpenCV odometry object per call); OpenCV's own thread
// pool may run inside.
#pragma once

#include <string>

#include "pipeline/core/frame.h"
#include "pipeline/core/types.h"
#include "pipeline/registration/icp.h"

namespace recon {

struct DenseRgbdResult {
  bool ok = false;     // OpenCV's compute() succeeded
  Rigid3d j_from_i;    // the guess when !ok
  std::string status;  // "ok" or why not
};

// source/target: colour (CV_8UC3 BGR) and depth (CV_32FC1 m, 0 = invalid) of the same size and
// intrinsics (the colour camera's; depth registered to it).
DenseRgbdResult AlignDenseRgbd(const Frame& source, const Frame& target, const Rigid3d& guess_j_from_i);

// The residual every candidate motion of a pair is compared by (hybrid alignment): the truncated
// quadratic (Black-Rangarajan / TLS) cost of the ICP score of the depth clouds under that motion,
// per source point in units of the correspondence radius r: fitness * (rmse / r)^2 + (1 - fitness),
// in [0, 1], lower is better. score: ScoreAlignment / RefineIcp's result with max distance r.
double TruncatedAlignmentCost(const IcpResult& score, double radius_m);

}  // namespace recon
