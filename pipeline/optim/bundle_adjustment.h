// RGB-D bundle adjustment: camera poses and 3-D landmarks refined jointly from feature tracks.
//
// Tracks: every (frame, keypoint index) observation is a node; each pairwise match (i, a)-(j, b)
// joins two nodes (union-find); a track is a connected set. A track naming two different keypoints
// of the same frame is inconsistent (a wrong match somewhere): with conflict_policy "drop" the
// whole track is dropped; with "prune" the observations of the conflicting frames are removed and
// the rest kept (if still >= min_track_length frames). Tracks shorter than min_track_length frames
// or with no valid depth are dropped.
//
// Landmarks (world frame, metres) start at the mean of the back-projections
// world_from_cam_f * Backproject(u, v, depth) of the track's observations with valid depth, under
// the initial poses. Observations whose initial landmark lies less than min_depth_m in front of the
// camera are dropped (they cannot be projected).
//
// Residuals per observation (camera frame: x right, y down, z forward; pixels: see core/camera.h):
//   reprojection  (Project(cam_from_world * X) - (u, v)) / pixel_sigma_px            (2 values)
//   depth         (z_cam(X) - depth) / sigma_z,  sigma_z = max(depth_sigma_min_m,
//                 depth_sigma_coeff_per_m * depth^2)   (0 where depth is invalid)    (1 value)
// in one block per observation with one Huber loss (scale huber_scale, in sigma units, over the
// norm of the 3 values; none when huber_scale == 0). Without use_depth_residual the block has the
// 2 reprojection values only.
// Relative-pose priors (optional): edges of the pose graph BA starts from, each adding the pose
// graph's residual (optim/pose_graph.h, weighted by the edge's information, no robust loss)
// between two optimised frames, so a few weak or biased tracks cannot bend the trajectory away
// from what the pairwise fits measured. Priors touching a frame outside the optimised component
// are left out.
// Intrinsics (fx, fy, cx, cy) are fixed; keypoints must already be undistorted.
// Solver: Ceres SPARSE_SCHUR by default (landmarks eliminated first), Levenberg-Marquardt.
// Gauge: only frames connected to each other through tracks can be refined together: the largest
// such component (ties: the one holding the smallest frame id) is optimised with its first frame
// held fixed; other frames keep their initial pose and are flagged.
// Windows (window_frames > 0): each window is one such adjustment of its frames, its context
// frames (and in the first window the first frame) held fixed as the gauge; windows
// run in parallel, one Ceres thread each. Counts and costs are summed over windows, RMSEs pooled;
// a landmark seen from two windows is counted in both.
//
// Determinism: identical inputs give bit-identical outputs for any num_threads unless
// allow_thread_nondeterminism is set (see that option; checked 1 vs 2 threads in
// tests/unit/optim_bundle_adjustment_test.cc). Thread safety: reentrant.
// Failure behaviour: bad options throw ConfigError; malformed input (match to a keypoint or frame
// that does not exist, size mismatch, non-finite keypoint) throws InputError("bundle_adjustment...", reason).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/optim/linear_solver.h"
#include "pipeline/optim/pose_graph.h"

namespace recon {

// Keypoints of one frame, as used by the matches below.
struct BaFrameObservations {
  std::vector<Eigen::Vector2d> keypoints_px;  // undistorted pixel (u, v)
  std::vector<double> depth_m;                // depth at the keypoint, metres along z; 0 (or <= 0) = invalid;
                                              // same length as keypoints_px
};

// Matches between keypoints of frames i and j (any i != j): (index in frame i, index in frame j).
struct BaMatchList {
  frame_id_t i = 0;
  frame_id_t j = 0;
  std::vector<std::pair<uint32_t, uint32_t>> matches;
};

enum class TrackConflictPolicy : uint8_t { kDrop = 0, kPrune = 1 };
Choices<TrackConflictPolicy> TrackConflictPolicyChoices();  // "drop" | "prune"

struct BundleAdjustmentOptions {
  double pixel_sigma_px = 1.0;                // standard deviation of keypoint positions, px; > 0
  double depth_sigma_coeff_per_m = 1.425e-3;  // depth sigma = coeff * depth^2 (Kinect, Khoshelham 2012), 1/m; >= 0
  double depth_sigma_min_m = 1e-3;            // floor of the depth sigma, m; > 0
  bool use_depth_residual = true;             // add the depth residual where depth is valid
  double huber_scale = 2.0;                   // Huber loss scale in sigma units; 0 = plain least squares; >= 0
  int min_track_length = 2;                   // minimum frames per track; >= 2
  TrackConflictPolicy conflict_policy = TrackConflictPolicy::kDrop;  // track with 2 keypoints in one frame
  double min_depth_m = 0.05;  // observations whose initial landmark is nearer (z_cam) are dropped, m; > 0
  // Windowed adjustment (cost linear in the session): runs of window_frames consecutive frames with
  // keypoints are adjusted separately, each with window_context_frames frames on either side held
  // at their initial pose (the pose graph's, which carries the loops between windows); a remainder
  // shorter than half a window joins the last one. 0, or a session of at most 1.5 windows: one
  // adjustment over all frames (as without windows).
  int window_frames = 0;           // >= 0
  int window_context_frames = 10;  // >= 0
  int max_iterations = 50;         // Ceres iterations; >= 1
  int num_threads = 1;             // Ceres threads, used only with allow_thread_nondeterminism; >= 1
  // Ceres' multi-threaded Schur elimination sums in scheduling order: with > 1 thread the result
  // changes in its last bits from run to run. false (default): the solve runs on 1 thread, so the
  // result is bit-identical for any num_threads; true: num_threads are used (faster, not bit-stable).
  bool allow_thread_nondeterminism = false;
  // SPARSE_SCHUR | ITERATIVE_SCHUR | DENSE_SCHUR | SPARSE_NORMAL_CHOLESKY
  ceres::LinearSolverType linear_solver = ceres::SPARSE_SCHUR;
  double function_tolerance = 1e-8;    // Ceres relative cost-change tolerance; > 0
  double gradient_tolerance = 1e-12;   // Ceres gradient tolerance; > 0
  double parameter_tolerance = 1e-10;  // Ceres relative step tolerance; > 0
  // First solve the landmarks alone with every pose held at its initial value, then everything:
  // the observation cost at the initial poses is then a fair "before" (landmarks fitted to them).
  // With the poses held the landmarks are independent: each is solved alone (its own
  // Levenberg-Marquardt, same residuals and loss, the tolerances below, at most 50 iterations), in
  // parallel over landmarks; iterations counts the joint solve only.
  bool structure_first = false;

  // Throws ConfigError(message, "bundle_adjustment.<field>").
  void Check() const;
};

struct BaTrackStats {
  int num_tracks_built = 0;          // connected sets of >= 2 observations
  int num_dropped_conflict = 0;      // dropped because of conflicting keypoints ("drop") or too short after "prune"
  int num_pruned_conflict = 0;       // kept after removing conflicting frames ("prune")
  int num_dropped_short = 0;         // fewer than min_track_length frames
  int num_dropped_no_depth = 0;      // no observation with valid depth
  int num_dropped_observations = 0;  // observations dropped by min_depth_m
};

struct BundleAdjustmentResult {
  std::vector<Rigid3d> world_from_cam;           // refined poses, one per input frame
  std::vector<bool> optimised;                   // false: frame not in the optimised component (pose = initial)
  std::vector<Eigen::Vector3d> landmarks_world;  // refined landmark positions, metres
  std::vector<int> landmark_num_observations;    // observations per landmark
  int num_landmarks = 0;
  int num_observations = 0;  // observations with a reprojection residual
  int num_depth_residuals = 0;
  BaTrackStats tracks;
  double reprojection_rmse_before_px = 0.0;  // RMS of the pixel error over all observations, initial state
  double reprojection_rmse_after_px = 0.0;   // the same after the solve
  double depth_rmse_before_m = 0.0;          // RMS of z_cam - depth over depth residuals
  double depth_rmse_after_m = 0.0;
  // At the initial poses with the landmarks fitted to them (structure_first; else the initial landmarks):
  double observation_cost_fixed_poses = 0.0;  // Ceres cost of the observations (robust loss applied)
  double reprojection_rmse_fixed_poses_px = 0.0;
  double depth_rmse_fixed_poses_m = 0.0;
  double observation_cost_after = 0.0;  // the same cost after the joint solve
  int num_pose_priors = 0;              // relative-pose priors in the problem
  double prior_chi2_before = 0.0;       // sum of the priors' chi2 at the initial poses
  double prior_chi2_after = 0.0;        // the same after the solve
  int iterations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  bool converged = false;
  std::string brief_report;
  std::string full_report;
};

// initial_world_from_cam and frames are indexed by frame_id_t (same length). pose_priors: see the
// top of this file (their kind is ignored); a malformed prior throws InputError("bundle_adjustment.pose_priors[k]").
BundleAdjustmentResult RunBundleAdjustment(const Intrinsics& intrinsics,
                                           const std::vector<Rigid3d>& initial_world_from_cam,
                                           const std::vector<BaFrameObservations>& frames,
                                           const std::vector<BaMatchList>& matches,
                                           const BundleAdjustmentOptions& options = {},
                                           const std::vector<PoseGraphEdge>& pose_priors = {});

// The fields of BundleAdjustmentOptions (refine_bundle lists them beside its own "enabled").
template <class V> void Visit(V& v, BundleAdjustmentOptions& o) {
  v("pixel_sigma_px", o.pixel_sigma_px, "px", "keypoint position noise", Positive());
  v("depth_sigma_coeff_per_m", o.depth_sigma_coeff_per_m, "1/m", "depth sigma = coeff * z^2", Min(0));
  v("depth_sigma_min_m", o.depth_sigma_min_m, "m", "floor of the depth sigma", Positive());
  v("use_depth_residual", o.use_depth_residual, "", "add the depth residual where depth is valid");
  v("huber_scale", o.huber_scale, "", "Huber scale in sigma units (0 = least squares)", Min(0));
  v("min_track_length", o.min_track_length, "frames", "shorter tracks are dropped", Min(2));
  v("conflict_policy", o.conflict_policy, "", "track with two keypoints in one frame", TrackConflictPolicyChoices());
  v("min_depth_m", o.min_depth_m, "m", "observations nearer than this are dropped", Positive());
  v("structure_first", o.structure_first, "", "solve the landmarks at the initial poses first, then everything");
  v("window_frames", o.window_frames, "frames", "adjust runs of this many frames separately (0 = all at once)", Min(0));
  v("window_context_frames", o.window_context_frames, "frames", "frames either side of a window held fixed in it",
    Min(0));
  VisitCeresControls(v, o, "Ceres iterations", BundleAdjustmentLinearSolverChoices());
}

}  // namespace recon
