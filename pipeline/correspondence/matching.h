// Descriptor matching between the keypoints of a source frame and a target frame (seed 000 step 3;
// seed 004's k-d tree search).
//
// Inputs are plain: one descriptor per row (cv::Mat, CV_32FC1 compared by L2, or CV_8UC1 compared
// by Hamming distance on the bits), and optionally one Laplacian sign per keypoint (SURF keeps it:
// only keypoints of equal sign are compared, Bay et al. 2006 section 4.1).
//
// Rules, in order, for each source keypoint s:
//  1. candidates: every target keypoint (equal Laplacian sign when gating is on);
//  2. best t and second best t' by distance (ties: the lower index wins);
//  3. Lowe's ratio test: kept when there is no second candidate or d(s,t) < ratio * d(s,t');
//  4. mutual check: kept when s is also the best source for t among the gated sources.
// Output: at most one match per source keypoint, sorted by s; with the mutual check also at most
// one per target keypoint. distance is L2 (not squared) for float, the bit count for binary.
//
// Methods: kBruteForce is exact. kKdTree (float only) uses FLANN randomised k-d trees
// (cv::flann::Index) with a bounded number of leaf checks: approximate, faster for large sets,
// deterministic because the trees are built from a fixed seed (OpenCV's thread-local RNG is
// seeded for the build and restored afterwards). Binary descriptors are always matched by brute
// force (Hamming), whatever the method.
//
// Failure behaviour: zero descriptors on either side -> empty result, no error. Mismatched
// descriptor types or widths, or a Laplacian list whose length differs from the descriptor rows,
// throws InputError (path "descriptors"). Thread safe (no shared state; the k-d tree path touches
// only the calling thread's OpenCV RNG, which it restores).
#pragma once

#include <opencv2/core.hpp>
#include <cstdint>
#include <string>
#include <vector>

namespace recon {

struct Match {
  int s = 0;             // source keypoint index (row of desc_s)
  int t = 0;             // target keypoint index (row of desc_t)
  float distance = 0.f;  // descriptor distance: L2 for float descriptors, Hamming bits for binary
  bool operator==(const Match& o) const { return s == o.s && t == o.t && distance == o.distance; }
};

enum class MatchMethod : uint8_t {
  kBruteForce = 0,  // exact; float via blocked matrix products, binary via popcount
  kKdTree = 1,      // FLANN randomised k-d trees (float only; binary falls back to brute force)
};
const char* ToString(MatchMethod m);

struct MatchOptions {
  float ratio = 0.8f;                             // Lowe ratio, (0, 1]; 1 disables the test
  bool mutual = true;                             // keep only mutual best matches (cross check)
  MatchMethod method = MatchMethod::kBruteForce;  // search method (see above)
  bool use_laplacian = true;                      // gate by Laplacian sign when both sign lists are given
  float max_distance = 0.f;                       // reject best matches farther than this; 0 = no limit
  int kdtree_trees = 4;                           // number of randomised k-d trees, >= 1
  int kdtree_checks = 64;                         // leaves visited per query, >= 1 (more = closer to exact)
  uint64_t kdtree_seed = 0x6b64747265650001ull;   // seed of the k-d tree construction
  void Check() const;                             // ConfigError keys are the field names ("ratio", ...)
};

// Counts of what happened to the source keypoints (each query lands in exactly one bucket).
struct MatchStats {
  int queries = 0;          // source keypoints
  int no_candidate = 0;     // no target with the same Laplacian sign (or no target at all)
  int too_far = 0;          // best distance above max_distance
  int ratio_rejected = 0;   // failed Lowe's ratio test
  int mutual_rejected = 0;  // failed the mutual check
  int kept = 0;             // returned matches
};

// lap_s / lap_t: empty (no gating) or one sign per descriptor row; gating needs both non-empty.
std::vector<Match> MatchDescriptors(const cv::Mat& desc_s, const cv::Mat& desc_t, const std::vector<int8_t>& lap_s,
                                    const std::vector<int8_t>& lap_t, const MatchOptions& opts,
                                    MatchStats* stats = nullptr);

}  // namespace recon
