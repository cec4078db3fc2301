// The configurable, ordered filter chain of one frame pair (seed 000 steps 4-8 plus seed 004's
// RANSAC): matches in, one reason code per match, the kept set, per-step counts and times, and
// the RANSAC transform out.
//
// Steps by name: "angle" (2-D), "lift", and the 3-D steps "distance", "rigid_distance", "area",
// "curvature", "ransac" (filters.h, ransac.h). Each name at most once; every 3-D step needs "lift"
// earlier in the list; "angle" may come anywhere. The default order is the paper's with RANSAC
// last; FilterChainOptions::Paper() is seed 000 exactly (no RANSAC, paper thresholds).
//
// Status (the pair is recorded and skipped by the stage, never a crash):
//   kTooFewMatches   fewer than min_matches input matches, or kept after a step before "lift";
//   kTooFewWithDepth fewer than min_with_depth kept after "lift";
//   kTooFewInliers   fewer than min_inliers kept after a later step, or RANSAC found no transform.
// The chain stops at the first failing step (later steps: ran = false); kept holds the survivors.
//
// Per-frame inputs (FrameKeypoints) are computed once per frame and shared by all its pairs:
// pixels from the features, points from LiftKeypoints, curvatures from ComputeKeypointCurvatures
// (curvature.h). Randomised steps draw from StepSeed(pair_seed, step name) (seeding.h).
// Throws InputError when a step lacks its per-keypoint input (lift: points; curvature:
// curvatures; angle: image_width) or a match index is out of range. Thread safe.
#pragma once

#include <string>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/correspondence/filters.h"
#include "pipeline/correspondence/matching.h"
#include "pipeline/correspondence/ransac.h"

namespace recon {

enum class PairStatus : uint8_t {
  kOk = 0,
  kTooFewMatches = 1,
  kTooFewWithDepth = 2,
  kTooFewInliers = 3,
};
const char* ToString(PairStatus s);  // "ok", "too_few_matches", "too_few_with_depth", "too_few_inliers"

// One frame's keypoint data, indexed by keypoint (Match::s / Match::t).
struct FrameKeypoints {
  std::vector<Eigen::Vector2f> pixels;  // (u, v), px
  std::vector<Eigen::Vector3d> points;  // camera frame, m; NaN = no depth; needed by "lift"
  std::vector<float> curvatures;        // NaN = undefined; needed by "curvature"
  int image_width = 0;                  // px; needed by "angle" (source frame's width)
};

struct FilterChainOptions {
  std::vector<std::string> steps = {"angle", "lift", "distance", "area", "curvature", "ransac"};  // order
  AngleFilterOptions angle;
  LiftOptions lift;
  DistanceFilterOptions distance;
  RigidDistanceFilterOptions rigid_distance;
  AreaFilterOptions area;
  CurvatureFilterOptions curvature;
  RansacOptions ransac;
  int min_matches = 8;     // >= 0, see PairStatus
  int min_with_depth = 6;  // >= 0
  int min_inliers = 6;     // >= 0
  // Throws ConfigError on an unknown or repeated step name ("steps"), a 3-D step without an
  // earlier "lift", or any invalid sub-option (all are checked, enabled or not). Keys are relative
  // to the chain's section: "steps", "min_matches", "angle.threshold_deg", "ransac.p_good", ...
  void Check() const;
  // Seed 000 as printed: angle 5 deg around the mean, lift, distance 10 cm around the mean, area
  // 0.25 cm^2 (absolute only, nearest triangles), curvature; no RANSAC.
  static FilterChainOptions Paper();
};
const std::vector<std::string>& KnownFilterSteps();
bool IsThreeDStep(const std::string& name);

struct StepReport {
  std::string name;
  bool ran = false;
  int input = 0;       // kept before the step
  int rejected = 0;    // marked by the step
  int iterations = 0;  // passes (iterative filters) or RANSAC samples
  double time_us = 0;  // wall time of the step, microseconds
};

struct FilterChainResult {
  PairStatus status = PairStatus::kOk;
  std::vector<RejectReason> reasons;  // one per input match
  std::vector<int> kept;              // indices into the input matches, ascending
  std::vector<StepReport> steps;      // one per configured step, in chain order
  bool has_transform = false;         // RANSAC ran and succeeded
  Rigid3d target_from_source;         // RANSAC's final transform (target camera <- source camera)
  RansacResult ransac;                // details when the ransac step ran (inliers index the matches)
  double total_time_us = 0;           // whole call, microseconds
  int Count(RejectReason r) const;
};

FilterChainResult ApplyFilterChain(const FilterChainOptions& opts, const std::vector<Match>& matches,
                                   const FrameKeypoints& source, const FrameKeypoints& target, uint64_t pair_seed);

}  // namespace recon
