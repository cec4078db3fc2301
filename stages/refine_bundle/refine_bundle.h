// Stage refine_bundle (global bundle refinement): 40_pairwise/ (+ frames, features,
// correspondences) -> 50_refined/.
//
// 1. Loop closures by place recognition (pipeline/retrieval/place_recognition.h): every
//    keyframe_every-th frame with features is a keyframe; a bag-of-words vocabulary is trained on
//    the keyframes' descriptors; each keyframe ranks the keyframes at least min_separation_frames
//    earlier by TF-IDF cosine similarity (through the index of loops.index: exact unless a query
//    reaches its budget), and the top_k are verified with the job's own matching
//    and filter chain (stages.filter_correspondences: ratio test, angle/distance/area/curvature
//    filters, seed 004's RANSAC), then scored with seed 004's S (loop_score.h: cone neighbourhood,
//    Butterworth range weight, Gaussian penalty below 17 valid pairs) over the matches with depth
//    under the RANSAC transform; S >= loops.score.accept_threshold (0.5) passes. The pair is then
//    aligned by align_pairs' machinery with the job's stages.align_pairs options
//    (pipeline/registration/pair_alignment.h) and accepted as a loop edge when the fit keeps at
//    least loops.min_inliers points at an inlier RMSE <= loops.max_inlier_rmse_m (S alone accepts
//    wrong RGB-D loops: seed 004's 0.15 m RANSAC gate and 3-degree cone are sized for laser scans).
//    The whole verification is VerifyPair (pipeline/retrieval/loop_verification.h).
// 2. Pose graph (pipeline/optim/pose_graph.h, Ceres): every ok edge of 40_pairwise (consecutive
//    pairs as trusted odometry edges; non-consecutive window pairs, with window_edges = robust, as
//    loop-kind edges under the robust loss and switchable constraints) plus the loop edges, each
//    weighted by its 6x6 information; initial poses = the odometry; first frame fixed.
// 3. Bundle adjustment (optional, pipeline/optim/bundle_adjustment.h): tracks from the kept
//    matches of every aligned pair and active loop, reprojection + depth residuals, Huber loss,
//    sparse Schur; initial poses = the pose graph's, its active edges as relative-pose priors. The
//    graph's information is first calibrated from its own chi2 (calibrate_information), and BA's
//    poses are kept only when they stay within the graph's uncertainty and lower its robust observation
//    cost (pipeline/optim/graph_consistency.h; refinement.yaml and the summary say which). Longer
//    sessions are adjusted in windows of bundle_adjustment.window_frames, each between frames held at
//    the pose graph's poses, so the cost stays linear in the session.
// Artifacts (in <workspace>/<session>/50_refined/):
//   trajectory.tum              refined poses (after BA when enabled, else pose graph), camera-to-
//                               world, world = first frame's camera, source timestamps; every
//                               extracted frame with an initial pose (disconnected ones keep the
//                               odometry pose and are listed in frames.tsv / the header)
//   trajectory_pose_graph.tum   after the pose graph only
//   graph.g2o                   the graph at the refined poses as solved (pipeline/optim/g2o.h
//                               EdgesAsSolved; vertex = frame id)
//   graph_ceres.g2o             the same without header, loop marks and FIX (Ceres' pose_graph_3d)
//   ceres_report.txt            Ceres FullReport of every solve
//   loops.tsv                   every verified candidate: query, candidate, rank, similarity,
//                               matches, kept, S, valid pairs, decision and reason; with the
//                               pose-graph switch and chi2 of accepted ones
//   frames.tsv                  frame id, timestamp, in the optimised component (1/0)
//   refinement.yaml             edge chi2 per dof before/after the calibration, the BA check
//   metrics.json / metrics.txt  with reference poses: ATE/RPE of odometry, pose graph and final
//   trajectory_top.png, ate_error.png  final trajectory vs reference
//   manifest.yaml               written last
// Determinism: loop verification runs OpenMP over candidates into fixed slots; Ceres runs on one
// thread unless allow_thread_nondeterminism: identical output for any thread count.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/stage/stage.h"
#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/optim/bundle_adjustment.h"
#include "pipeline/optim/scan_registration.h"
#include "pipeline/optim/pose_graph.h"
#include "pipeline/retrieval/loop_score.h"
#include "pipeline/retrieval/place_recognition.h"
#include "stages/refine_bundle/laser_loops.h"

namespace recon {

struct LoopDetectionOptions {
  bool enabled = true;
  int keyframe_every = 1;                  // frames: every n-th frame with features is a keyframe
  int min_separation_frames = 30;          // frames: a candidate lies at least this far back in the session
  int top_k = 3;                           // candidates verified per keyframe
  double min_similarity = 0.05;            // BoW cosine below this is not verified
  double ransac_inlier_threshold_m = 0.0;  // m, RANSAC inlier distance for loop pairs (0 = the filter chain's)
  int min_inliers = 20;                    // accepted loops need this many inliers of the alignment fit
  double max_inlier_rmse_m = 0.02;         // m, and at most this inlier RMSE
  VocabularyOptions vocabulary;
  LoopIndexOptions index;  // candidate search in bounded time per keyframe (place_recognition.h)
  LoopScoreOptions score;
};

// The stage's BA defaults differ from the library's Kinect model (sigma_z = 1.425e-3 z^2, floor
// 1 mm): real keypoint depths scatter about 3x that model (tum_fr1_rpy residuals against the
// reference, benchmarks/accuracy/correspondence_truth_histograms.sh), and with the library's
// sigmas BA made fr1/rpy worse than the pose graph it starts from (figures:
// benchmarks/accuracy/results/2026-12-18-figures-from-comments.md).
inline BundleAdjustmentOptions StageBundleAdjustmentDefaults() {
  BundleAdjustmentOptions o;
  o.depth_sigma_coeff_per_m = 5e-3;
  o.depth_sigma_min_m = 0.01;
  o.huber_scale = 1.0;
  o.structure_first = true;  // the refinement check compares against landmarks fitted at the graph's poses
  // Speed (issue 23; before/after in benchmarks/runtime/results/2026-12-18-rpy-rate.md): two-view
  // tracks are half the landmarks but constrain little beyond the pose priors of the same pairs;
  // the joint solve stops once an iteration lowers the cost by less than 1e-5 of it, as the last
  // iterations move the poses far less than their error.
  o.min_track_length = 3;
  o.function_tolerance = 1e-5;
  // Windows keep the cost linear in the session; sessions up to 300 frames (fr1/rpy's 200, the
  // default job's) are still adjusted as a whole.
  o.window_frames = 200;
  return o;
}
// The stage's pose graph: Ceres stops once an iteration lowers the cost by less than 1e-6 of it
// (issue 23: on sessions that revisit places many times each iteration's factorisation grows faster
// than the session, and the last iterations of a 1e-12 tolerance move the poses far less than their error).
inline PoseGraphOptions StagePoseGraphDefaults() {
  PoseGraphOptions o;
  o.function_tolerance = 1e-6;
  return o;
}

struct BundleAdjustmentStageOptions {
  bool enabled = true;
  bool pose_priors = true;  // the pose graph's active edges as relative-pose priors in BA
  // BA kept when its edge-chi2 increase is under this chi2(6 m) quantile and no edge ends above its chi2(6) quantile
  // (Sidak over the edges; graph_consistency.h); 1 = always kept
  double keep_quantile = 0.99;
  BundleAdjustmentOptions solver = StageBundleAdjustmentDefaults();
};

// Non-consecutive align_pairs edges: robust (loop-kind, under the robust loss and switches) or
// trusted (odometry-kind).
enum class WindowEdges : uint8_t { kRobust = 0, kTrusted = 1 };
inline Choices<WindowEdges> WindowEdgesChoices() {
  return {{"robust", WindowEdges::kRobust}, {"trusted", WindowEdges::kTrusted}};
}

// Laser sessions (stages.refine_bundle.laser; hashed only for laser sessions), slam6d's global
// registration (seed 001): from align_pairs' odometry, optionally each scan registered again to the
// union of the scans before it (metascan), then global relaxation (optim/scan_registration.h
// RelaxScans: ICP between overlapping pairs of nearby scans, pose graph, re-matched until the poses settle).
// With neither, the pose graph of align_pairs' ICP edges (stages.refine_bundle.pose_graph).
// Loops (laser_loops.h) found by place recognition join a pose graph of align_pairs' edges first
// (or the ICP-edge graph itself): its poses are the relaxation's and the metascan's start, so the
// revisited scans overlap again where the odometry had drifted them apart.
struct RefineLaserOptions {
  LaserLoopOptions loops;         // place-recognition loops (laser_loops.h)
  bool metascan = false;          // sequential metascan ICP from the odometry before relaxing
  bool relax = true;              // global relaxation over all overlapping pairs
  double voxel_size_m = 0.03;     // the scans' clouds voxel-downsampled, m; > 0
  double normal_radius_m = 0.09;  // normals re-estimated on the voxels within this radius, m; 0 = grid normals
  IcpOptions metascan_icp = [] {  // metascan: icp.cloud.voxel_size_m thins the union
    IcpOptions o;
    o.max_correspondence_distance_m = 0.1;
    o.max_iterations = 50;
    o.cloud.voxel_size_m = 0.03;
    return o;
  }();
  ScanRelaxationOptions relaxation = [] {
    ScanRelaxationOptions r;
    r.icp.max_correspondence_distance_m = 0.05;
    r.icp.max_iterations = 30;
    return r;
  }();
};

struct RefineBundleOptions {
  LoopDetectionOptions loops;
  WindowEdges window_edges = WindowEdges::kRobust;
  bool calibrate_information = true;  // rescale edge information by the first solve's chi2 per dof, then re-solve
  PoseGraphOptions pose_graph = StagePoseGraphDefaults();
  BundleAdjustmentStageOptions bundle_adjustment;
  TrajectoryMetricsOptions evaluation;
  RefineLaserOptions laser;  // laser sessions only (above)
  void Check() const;
};

template <class V> void Visit(V& v, RefineLaserOptions& o) {
  v.Section("loops", o.loops, "loop closures by laser place recognition (seed 004 scene database)");
  v("metascan", o.metascan, "", "each scan registered again to the union of the earlier ones (from the odometry)");
  v("relax", o.relax, "", "global relaxation: ICP of every overlapping pair, pose graph, repeated");
  v("voxel_size_m", o.voxel_size_m, "m", "scans voxel-downsampled", Positive());
  v("normal_radius_m", o.normal_radius_m, "m",
    "metascan and relaxation: normals re-estimated on the voxels within this radius (0 = the scan grid's)", Min(0));
  v.Section("metascan_icp", o.metascan_icp, "the metascan ICP");
  v.Section("relaxation", o.relaxation, "global relaxation (pairs, overlap, rounds, pose graph)");
}

template <class V> void Visit(V& v, LoopDetectionOptions& o) {
  v("enabled", o.enabled, "", "search loop closures by place recognition");
  v("keyframe_every", o.keyframe_every, "frames", "every n-th frame with features is a keyframe", Min(1));
  v("min_separation_frames", o.min_separation_frames, "frames", "candidates lie at least this far back", Min(1));
  v("top_k", o.top_k, "", "candidates verified per keyframe", Min(1));
  v("min_similarity", o.min_similarity, "", "BoW cosine below this is not verified", Range(0, 1));
  v("ransac_inlier_threshold_m", o.ransac_inlier_threshold_m, "m",
    "RANSAC inlier distance for loop pairs (0 = stages.filter_correspondences' value)", Min(0));
  v("min_inliers", o.min_inliers, "", "an accepted loop needs this many inliers of the alignment fit", Min(3));
  v("max_inlier_rmse_m", o.max_inlier_rmse_m, "m", "and an inlier RMSE at most this", Positive());
  v.Section("vocabulary", o.vocabulary, "bag-of-words vocabulary trained on the session's keyframes");
  v.Section("index", o.index, "candidate search: keyframe clusters, most similar leader first, a budget per query");
  v.Section("score", o.score, "seed 004's place-recognition score S");
}
template <class V> void Visit(V& v, BundleAdjustmentStageOptions& s) {
  v("enabled", s.enabled, "", "run bundle adjustment after the pose graph");
  v("pose_priors", s.pose_priors, "", "the pose graph's active edges as relative-pose priors");
  v("keep_quantile", s.keep_quantile, "",
    "BA kept when its edge-chi2 increase and each edge's chi2 are under this quantile (1 = always)", Range(0.5, 1));
  Visit(v, s.solver);
}
template <class V> void Visit(V& v, RefineBundleOptions& o) {
  v.Section("loops", o.loops, "loop closures by place recognition (seed 004)");
  v("window_edges", o.window_edges, "", "non-consecutive align_pairs edges: robust (as loops) or trusted (as odometry)",
    WindowEdgesChoices());
  v("calibrate_information", o.calibrate_information, "",
    "rescale each edge class's information so its chi2 matches its dof, then re-solve");
  v.Section("pose_graph", o.pose_graph, "Ceres pose graph (seed 001 global relaxation)");
  v.Section("bundle_adjustment", o.bundle_adjustment, "RGB-D bundle adjustment after the pose graph");
  v.Section("evaluation", o.evaluation, "ATE/RPE against the reference poses (TUM protocol)");
  v.Section("laser", o.laser, "laser sessions: metascan and global relaxation (seed 001)");
}

RefineBundleOptions RefineBundleOptionsFromJob(const JobSpec& job);
const StageDef& RefineBundleStage();

}  // namespace recon
