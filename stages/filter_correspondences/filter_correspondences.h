// Stage filter_correspondences: 20_features/ -> 30_correspondences/.
//
// Pairs: consecutive frames (the paper), or each frame with the next `window` frames. Per pair:
// descriptor matching (Lowe ratio, mutual check, Laplacian gating for SURF, Hamming for binary
// descriptors), then the ordered filter chain of pipeline/correspondence/filter_chain.h
// (angle, lift, distance, rigid_distance, area, curvature, RANSAC; each on or off by the list).
// Artifacts (in <workspace>/<session>/30_correspondences/):
//   pairs.tsv                 i, j, why the pair was chosen
//   NNNNNN_NNNNNN.corr        matches with the filter that rejected each (corr_file.h)
//   stats.csv                 per pair: status, counts after every step, time per step (us)
//   quality.csv               with reference poses: per pair, true inliers among the matches with
//                             depth, kept true/false, and per filter the true/false matches it removed
//   pictures/NNNNNN_NNNNNN.png  chosen pairs drawn as in the paper's Figs. 5-7
//   manifest.yaml             written last
// A pair that fails (too few matches / with depth / inliers) is recorded with its reason code and
// the stage goes on; it fails only when more than max_failed_fraction of the pairs fail.
// Curvatures are computed once per frame and shared by its pairs. OpenMP over frames, then over
// pairs; randomness seeded from (job seed, i, j): identical output for any thread count.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/correspondence/filter_chain.h"
#include "pipeline/stage/stage.h"

namespace recon {

struct PairSelectionOptions {
  std::string mode = "consecutive";  // consecutive (i, i+1) | window (i, i+1..i+window)
  int window = 1;                    // frames, partners per frame in window mode
};

struct FilterCorrespondencesOptions {
  PairSelectionOptions pairs;
  MatchOptions matching;
  FilterChainOptions filters;
  int picture_every = 50;            // draw pair k when k % picture_every == 0 (0 = no pictures)
  double true_inlier_m = 0.02;       // m, with reference poses: a match is true when the true motion
                                     // maps it within this distance (quality.csv, precision/recall)
  double max_failed_fraction = 0.5;  // share of failed pairs above which the stage fails
  void Check() const;
};

template <class V> void Visit(V& v, PairSelectionOptions& o) {
  v("mode", o.mode, "", "consecutive (i, i+1), or window (i with the next `window` frames)",
    OneOf({"consecutive", "window"}));
  v("window", o.window, "frames", "partners per frame in window mode", Min(1));
}
template <class V> void Visit(V& v, MatchOptions& o) {
  v("ratio", o.ratio, "", "Lowe ratio test (1 = off)", Range(1e-6, 1));
  v("mutual", o.mutual, "", "keep only mutual best matches");
  v("method", o.method, "", "nearest-neighbour search",
    Choices<MatchMethod>({{"brute", MatchMethod::kBruteForce}, {"kdtree", MatchMethod::kKdTree}}));
  v("use_laplacian", o.use_laplacian, "", "match only keypoints with the same Laplacian sign (SURF)");
  v("max_distance", o.max_distance, "", "reject best matches farther than this (0 = no limit)", Min(0));
  v("kdtree_trees", o.kdtree_trees, "", "randomised k-d trees", Min(1));
  v("kdtree_checks", o.kdtree_checks, "", "leaves visited per query", Min(1));
}
inline Choices<CentreEstimate> CentreChoices() {
  return Choices<CentreEstimate>({{"mean", CentreEstimate::kMean}, {"median", CentreEstimate::kMedian}});
}
template <class V> void Visit(V& v, AngleFilterOptions& o) {
  v("threshold_deg", o.threshold_deg, "deg", "reject |angle - centre| > max(threshold, std_factor * sigma)", Positive());
  v("std_factor", o.std_factor, "", "widening by the standard deviation (0 = paper)", Min(0));
  v("centre", o.centre, "", "centre of the angles (paper: mean)", CentreChoices());
  v("max_iterations", o.max_iterations, "", "passes at most", Min(1));
  v("min_pairs", o.min_pairs, "", "no pass with fewer kept pairs", Min(2));
}
template <class V> void Visit(V& v, LiftOptions& o) {
  v("min_depth_m", o.min_depth_m, "m", "a point needs z > this", Min(0));
  v("max_depth_m", o.max_depth_m, "m", "and z <= this (0 = no limit)", Min(0));
}
template <class V> void Visit(V& v, DistanceFilterOptions& o) {
  v("threshold_m", o.threshold_m, "m", "reject |d - centre| > max(threshold, std_factor * sigma)", Positive());
  v("std_factor", o.std_factor, "", "widening by the standard deviation (0 = paper)", Min(0));
  v("centre", o.centre, "", "centre of the distances", CentreChoices());
  v("max_iterations", o.max_iterations, "", "passes at most", Min(1));
  v("min_pairs", o.min_pairs, "", "no pass with fewer kept pairs", Min(2));
}
template <class V> void Visit(V& v, RigidDistanceFilterOptions& o) {
  v("tolerance_m", o.tolerance_m, "m", "absolute edge-length tolerance", Min(0));
  v("relative_tolerance", o.relative_tolerance, "", "plus this fraction of the longer edge", Min(0));
  v("partners", o.partners, "", "partners per entry", Min(1));
  v("min_agree_fraction", o.min_agree_fraction, "", "reject entries agreeing with fewer partners", Range(1e-9, 1));
  v("max_iterations", o.max_iterations, "", "passes at most", Min(1));
  v("min_pairs", o.min_pairs, "", "no pass with fewer kept pairs", Min(3));
}
template <class V> void Visit(V& v, AreaFilterOptions& o) {
  v("threshold_m2", o.threshold_m2, "m^2", "absolute triangle-area tolerance (paper 0.25 cm^2)", Min(0));
  v("relative_tolerance", o.relative_tolerance, "", "plus this fraction of the larger area (0 = paper)", Min(0));
  v("selection", o.selection, "", "how triangles are chosen",
    Choices<TriangleSelection>({{"random", TriangleSelection::kRandom}, {"nearest", TriangleSelection::kNearest}}));
  v("triangles_per_point", o.triangles_per_point, "", "triangles an entry takes part in", Min(1));
  v("max_bad_fraction", o.max_bad_fraction, "", "reject entries in more bad triangles than this", Range(0, 0.999999));
  v("adaptive", o.adaptive, "", "lower the limit with the set's median bad fraction");
  v("max_iterations", o.max_iterations, "", "passes at most", Min(1));
  v("min_pairs", o.min_pairs, "", "no pass with fewer kept pairs", Min(3));
}
template <class V> void Visit(V& v, CurvatureFilterOptions& o) {
  v("radius_m", o.radius_m, "m", "neighbourhood radius in the frame's cloud", Positive());
  v("max_samples_per_axis", o.max_samples_per_axis, "", "window subsampled to this many rows/columns", Min(3));
  v("min_neighbors", o.min_neighbors, "", "fewer neighbours: curvature undefined", Min(3));
  v("max_difference", o.max_difference, "", "reject |c_s - c_t| > this (curvature in [0, 1/3])", Positive());
  v("reject_undefined", o.reject_undefined, "", "also reject when a curvature is undefined");
}
template <class V> void Visit(V& v, RansacOptions& o) {
  v("method", o.method, "", "paper_goodsac (seed 004 quadruples) or adaptive (3-point)",
    Choices<RansacMethod>({{"paper_goodsac", RansacMethod::kPaperGoodsac}, {"adaptive", RansacMethod::kAdaptive}}));
  v("inlier_threshold_m", o.inlier_threshold_m, "m", "inlier distance", Positive());
  v("p_good", o.p_good, "", "probability a correspondence is good (L = log p_fail / log(1 - p_good^4))",
    Range(1e-6, 0.999999));
  v("p_fail", o.p_fail, "", "accepted failure probability", Range(1e-12, 0.999999));
  v("goodsac_candidates", o.goodsac_candidates, "", "candidate quadruples from the inlier set", Min(1));
  v("goodsac_max_kept", o.goodsac_max_kept, "", "cluster until fewer candidates remain", Min(2));
  v("goodsac_min_spread_m", o.goodsac_min_spread_m, "m", "minimum source distance inside a sample", Min(0));
  v("kmeans_rotation_scale_m", o.kmeans_rotation_scale_m, "m/rad", "rotation weight in the K-means feature", Positive());
  v("confidence", o.confidence, "", "adaptive: confidence", Range(1e-6, 0.999999999));
  v("min_iterations", o.min_iterations, "", "adaptive: minimum samples", Min(1));
  v("max_iterations", o.max_iterations, "", "adaptive: maximum samples", Min(1));
  v("refine", o.refine, "", "robust refit loop on the inliers");
  v("refine_iterations", o.refine_iterations, "", "refits", Min(1));
  v("refine_sigma_factor", o.refine_sigma_factor, "", "gate of the refits in robust sigmas", Positive());
  v("refine_min_threshold_m", o.refine_min_threshold_m, "m", "smallest refit gate", Positive());
  v("residual_scale", o.residual_scale, "", "noise scale of the gates",
    Choices<ResidualScale>({{"none", ResidualScale::kNone}, {"depth_squared", ResidualScale::kDepthSquared}}));
  v("kept_sigma_factor", o.kept_sigma_factor, "", "tight gate of the kept set (0 = paper threshold)", Min(0));
  v("kept_max_residual_m", o.kept_max_residual_m, "m", "kept set: at most this residual to the final transform (0 = no cap)",
    Min(0));
  v("weighted_refit", o.weighted_refit, "", "final refits weighted by the inverse noise variance 1 / s_i^2");
}
template <class V> void Visit(V& v, FilterChainOptions& o) {
  v("steps", o.steps, "", "filters in order: angle, lift, distance, rigid_distance, area, curvature, ransac");
  v.Section("angle", o.angle, "2-D angle filter (seed 000 eq. 1)");
  v.Section("lift", o.lift, "lift to 3-D with depth");
  v.Section("distance", o.distance, "3-D distance filter (seed 000 eq. 2)");
  v.Section("rigid_distance", o.rigid_distance, "rigid-invariant pairwise distance filter");
  v.Section("area", o.area, "triangle area filter");
  v.Section("curvature", o.curvature, "surface curvature filter");
  v.Section("ransac", o.ransac, "RANSAC with quadruples, GOODSAC, K-means (seed 004)");
  v("min_matches", o.min_matches, "matches", "fewer input matches: pair fails (too_few_matches)", Min(0));
  v("min_with_depth", o.min_with_depth, "matches", "fewer after lift: too_few_with_depth", Min(0));
  v("min_inliers", o.min_inliers, "matches", "fewer after a later step: too_few_inliers", Min(0));
}
template <class V> void Visit(V& v, FilterCorrespondencesOptions& o) {
  v.Section("pairs", o.pairs, "which frame pairs");
  v.Section("matching", o.matching, "descriptor matching");
  v.Section("filters", o.filters, "the correspondence filter chain");
  v("picture_every", o.picture_every, "pairs", "draw every n-th pair as a PNG (0 = none)", Min(0));
  v("true_inlier_m", o.true_inlier_m, "m", "with reference poses: true inlier distance for precision/recall", Positive());
  v("max_failed_fraction", o.max_failed_fraction, "", "share of failed pairs above which the stage fails", Range(0, 1));
}

FilterCorrespondencesOptions FilterCorrespondencesOptionsFromJob(const JobSpec& job);
const StageDef& FilterCorrespondencesStage();

}  // namespace recon
