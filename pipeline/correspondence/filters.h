// Correspondence filters of seed 000 (steps 4-8) over one frame pair: angle (2-D), lift to 3-D,
// distance, rigid-invariant distance, area and curvature (3-D). RANSAC lives in ransac.h, the
// ordered chain of all of them in filter_chain.h.
//
// Data: a CorrespondenceSet holds one entry per match, with the source and target keypoint pixel,
// the 3-D points in each camera's own frame (x right, y down, z forward, metres) and the
// keypoint curvatures, plus a reason code. Every filter reads only the entries still kKept,
// marks the ones it rejects with its own reason and never touches an already rejected entry, so
// after a chain each entry says which step removed it.
//
// Common rule of the two "mean and standard deviation" filters (angle, distance; the paper's
// wording: "with a mean and a standard deviation, a pair exceeding a preset threshold is
// eliminated", "the process is iterative"): per pass, over the kept entries,
//     centre = mean (paper) or median of the values,  sigma = population standard deviation,
//     reject v when |v - centre| > max(threshold, std_factor * sigma).
// Passes repeat until a pass removes nothing, at most max_iterations passes, and stop early when
// fewer than min_pairs entries are kept. std_factor = 0 (the default) is the paper's reading: the
// threshold is an angle (5 degrees) / a length (10 cm), so it is used as such around the mean and
// the standard deviation only widens it on request (std_factor > 0 keeps true matches on large
// motions where the spread of true angles exceeds the fixed threshold).
// Centre: the angle filter defaults to the paper's mean. The distance filter defaults to the
// median: outliers surviving the angle filter have distances up to metres and pull the mean of the
// first pass by several cm, after which the 10 cm band around it can slide off the true pairs
// (measured on the synthetic 1000-match pair at 30% outliers: one seed in three lost 64% of the
// true pairs with the mean, none with the median). FilterChainOptions::Paper() uses the mean.
//
// All functions are deterministic (randomised ones take a seed) and thread safe on distinct sets.
// Bad options throw ConfigError from Check(); inconsistent set sizes are bugs (RECON_CHECK).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/correspondence/matching.h"

namespace recon {

// Why a match was removed. Values are stable (stored in artifacts).
enum class RejectReason : uint8_t {
  kKept = 0,
  kRatio = 1,          // matching: Lowe's ratio test
  kMutual = 2,         // matching: not a mutual best match
  kAngle = 3,          // 2-D angle filter (seed 000 eq. 1)
  kNoDepth = 4,        // lift: no valid depth at either keypoint (or outside the depth range)
  kDistance = 5,       // 3-D distance filter (seed 000 eq. 2)
  kRigidDistance = 6,  // rigid-invariant pairwise distance filter
  kArea = 7,           // triangle area filter
  kCurvature = 8,      // surface curvature filter
  kRansac = 9,         // RANSAC / GOODSAC outlier (seed 004)
};
constexpr int kNumRejectReasons = 10;
// "kept", "ratio", "mutual", "angle", "no_depth", "distance", "rigid_distance", "area",
// "curvature", "ransac".
const char* ToString(RejectReason r);
// Inverse of ToString; false on an unknown name.
bool ParseRejectReason(const std::string& name, RejectReason* out);

struct CorrespondenceSet {
  std::vector<Eigen::Vector2f> pixel_s, pixel_t;  // keypoint pixels (u, v), px, in each image
  std::vector<Eigen::Vector3d> point_s, point_t;  // 3-D points, each camera's frame, m; NaN = no depth
  std::vector<float> curvature_s, curvature_t;    // keypoint curvatures (curvature.h); NaN = undefined
  std::vector<RejectReason> reason;               // per entry; kKept until a filter rejects it

  size_t size() const { return reason.size(); }
  int NumKept() const;
  std::vector<int> KeptIndices() const;  // ascending
};

// Gathers a set from matches and per-keypoint data of the two frames. points_* and curvatures_*
// may be empty (entries become NaN); otherwise they are indexed by keypoint like pixels_*.
// Throws InputError when a match index is outside a keypoint list.
CorrespondenceSet GatherCorrespondences(const std::vector<Match>& matches, const std::vector<Eigen::Vector2f>& pixels_s,
                                        const std::vector<Eigen::Vector2f>& pixels_t,
                                        const std::vector<Eigen::Vector3d>& points_s,
                                        const std::vector<Eigen::Vector3d>& points_t,
                                        const std::vector<float>& curvatures_s, const std::vector<float>& curvatures_t);

struct FilterStats {
  int input = 0;       // kept entries before the filter
  int rejected = 0;    // entries the filter marked
  int iterations = 0;  // passes run (iterative filters), 1 otherwise
};

enum class CentreEstimate : uint8_t { kMean = 0, kMedian = 1 };
const char* ToString(CentreEstimate c);

// ---- Angle filter (2-D, seed 000 eq. 1) ----
// The target image is drawn right of the source image (shifted by the image width W); the angle
// of match i is atan2(v_t - v_s, u_t + W - u_s) in degrees, in (-90, 90) for in-image pixels.
struct AngleFilterOptions {
  double threshold_deg = 5.0;  // reject |angle - centre| > max(threshold_deg, std_factor * sigma), deg, > 0
  double std_factor = 0.0;     // widening by the standard deviation; 0 = paper (fixed threshold), >= 0
  CentreEstimate centre = CentreEstimate::kMean;  // paper: mean (eq. 1)
  int max_iterations = 20;                        // passes at most, >= 1
  int min_pairs = 3;                              // no pass when fewer entries are kept, >= 2
  void Check() const;
};
FilterStats AngleFilter(const AngleFilterOptions& opts, int image_width_px, CorrespondenceSet* set);
// Match-line angle of one pair, degrees (exposed for tests and statistics).
double MatchLineAngleDeg(const Eigen::Vector2f& pixel_s, const Eigen::Vector2f& pixel_t, int image_width_px);

// ---- Lift to 3-D (seed 000 step 5) ----
struct LiftOptions {
  double min_depth_m = 0.0;  // a point needs z > min_depth_m, m, >= 0
  double max_depth_m = 0.0;  // and z <= max_depth_m when > 0 (0 = no upper limit), m
  void Check() const;
};
// Rejects (kNoDepth) entries whose source or target point is non-finite or outside the depth range.
FilterStats LiftFilter(const LiftOptions& opts, CorrespondenceSet* set);
// Per-frame lifting of keypoints: depth of the nearest pixel, back-projected through the keypoint's
// sub-pixel position; NaN point when the pixel is outside the image or its depth is 0 / non-finite.
// depth_m: CV_32FC1 metres registered to the keypoint image; throws InputError otherwise.
std::vector<Eigen::Vector3d> LiftKeypoints(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                                           const std::vector<Eigen::Vector2f>& pixels);

// ---- Distance filter (3-D, seed 000 eq. 2) ----
// Value per entry: |p_t - p_s| (metres). Only meaningful for small rotations between the frames
// (a true pair's distance grows with |p| times the rotation angle); see the rigid variant below.
struct DistanceFilterOptions {
  double threshold_m = 0.10;  // reject |d - centre| > max(threshold_m, std_factor * sigma), m, > 0
  double std_factor = 0.0;    // 0 = paper, >= 0
  CentreEstimate centre = CentreEstimate::kMedian;  // paper: mean (see the header comment)
  int max_iterations = 20;                          // >= 1
  int min_pairs = 3;                                // >= 2
  void Check() const;
};
FilterStats DistanceFilter(const DistanceFilterOptions& opts, CorrespondenceSet* set);

// ---- Rigid-invariant distance filter (CorrespondenceRejectorPoly-like) ----
// A rigid motion keeps pairwise distances: for entry i and a partner j, the edge agrees when
// | |p_s,i - p_s,j| - |p_t,i - p_t,j| | <= tolerance_m + relative_tolerance * max(both lengths).
// Partners: all other kept entries when at most `partners` of them, else `partners` drawn
// uniformly with replacement (seeded), drawn once. Entry i is rejected when the fraction of
// agreeing partners, among those not rejected yet, is below min_agree_fraction; passes repeat
// (dropping the edges to rejected partners) until none is removed.
struct RigidDistanceFilterOptions {
  double tolerance_m = 0.03;         // absolute edge-length tolerance, m, >= 0
  double relative_tolerance = 0.05;  // plus this fraction of the longer edge, >= 0
  int partners = 40;                 // partners per entry, >= 1
  double min_agree_fraction = 0.5;   // in (0, 1]
  int max_iterations = 3;            // >= 1
  int min_pairs = 4;                 // no pass when fewer are kept, >= 3
  void Check() const;
};
FilterStats RigidDistanceFilter(const RigidDistanceFilterOptions& opts, uint64_t seed, CorrespondenceSet* set);

// ---- Area filter (seed 000 step 7) ----
// Triangle (i, j, k) is bad when |A_s - A_t| > threshold_m2 + relative_tolerance * max(A_s, A_t),
// A = half the cross-product norm of the triangle's 3-D points in each frame.
// Triangles: each kept entry i draws ceil(triangles_per_point / 3) triangles (i, j, k): kRandom
// with j != k != i uniform among the kept entries (seeded); kNearest from i's nearest kept
// neighbours in the source frame n1, n2, ... as (i, n_m, n_m+1) (exact k-d tree search, knn.h). Every triangle votes
// for its three vertices, so an entry takes part in about triangles_per_point triangles. Triangles are drawn and tested
// once. Voting: an entry is rejected when more than `limit` of the triangles it takes part in (among those whose three
// vertices are still kept) are bad. A true entry expects a bad fraction of about 1 - (1 - outlier ratio)^2 (0.51 at 30%
// outliers); a wrong one only about 0.6-0.8 even with clean partners (a vertex moved along the opposite edge keeps the
// area). So a fixed limit either misses wrong entries in a clean set or rejects true ones in a dirty set; with adaptive
// (default) each pass uses limit = min(max_bad_fraction, (1 + m) / 2), m the median bad fraction
// of the kept entries (the true entries' level while they are the majority): 0.75 at 30%
// outliers, 0.5 once the set is clean. adaptive = false: limit = max_bad_fraction. Passes repeat,
// dropping triangles with a rejected vertex, until none is removed.
// The paper's absolute 0.25 cm^2 alone only suits small, low-noise triangles (kNearest on close
// range data): under Kinect noise (~1 cm at 3 m) any triangle of a few cm has area errors of
// several cm^2, so the default adds a 10% relative term and large random triangles.
enum class TriangleSelection : uint8_t { kRandom = 0, kNearest = 1 };
const char* ToString(TriangleSelection t);
struct AreaFilterOptions {
  double threshold_m2 = 2.5e-5;      // absolute area tolerance, m^2 (paper: 0.25 cm^2), >= 0
  double relative_tolerance = 0.10;  // plus this fraction of the larger area (0 = paper), >= 0
  TriangleSelection selection = TriangleSelection::kRandom;
  int triangles_per_point = 24;    // triangles an entry takes part in, on average, >= 1
  double max_bad_fraction = 0.75;  // upper limit of the bad fraction, in [0, 1)
  bool adaptive = true;            // lower the limit with the set's median bad fraction (above)
  int max_iterations = 5;          // >= 1
  int min_pairs = 5;               // no pass when fewer are kept, >= 3
  void Check() const;
};
FilterStats AreaFilter(const AreaFilterOptions& opts, uint64_t seed, CorrespondenceSet* set);

// ---- Curvature filter (seed 000 step 8) ----
// Curvatures come per frame from ComputeKeypointCurvatures (curvature.h) with the same options.
// The paper gives neither radius nor threshold. Measured on the synthetic pairs (Kinect noise, all
// 3000 matches of three seeds, before any other filter), fraction with |c_s - c_t| > 0.06:
// radius 0.02 m: true pairs 4.5%, wrong pairs 50%; radius 0.04 m: true 1.7%, wrong 54%; hence
// 0.04 m. (Later in the chain few wrong pairs are left, so there it mostly costs true pairs: 8 of
// 565 on the real TUM test pair, none of them wrong.)
struct CurvatureFilterOptions {
  double radius_m = 0.04;         // neighbourhood radius, m, > 0
  int max_samples_per_axis = 11;  // image window subsampled to at most this many rows/columns, >= 3
  int min_neighbors = 8;          // fewer valid neighbours -> curvature undefined (NaN), >= 3
  double max_difference = 0.06;   // reject |c_s - c_t| > max_difference (curvature in [0, 1/3]), > 0
  bool reject_undefined = false;  // also reject when either curvature is undefined
  void Check() const;
};
FilterStats CurvatureFilter(const CurvatureFilterOptions& opts, CorrespondenceSet* set);

}  // namespace recon
