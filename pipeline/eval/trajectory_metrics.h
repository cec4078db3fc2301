// Trajectory accuracy, TUM RGB-D benchmark protocol (Sturm et al. 2012; evaluate_ate.py,
// evaluate_rpe.py, associate.py).
//
// Inputs: estimated and ground-truth world_from_cam trajectories (io/tum_trajectory.h), seconds
// and metres; each in its own world frame.
// 1. Association (associate.py): all (estimate, ground truth) stamp pairs with
//    |t_est - (t_gt + offset)| < max_dt_s, taken greedily by increasing |dt|, each stamp used at
//    most once; the result is ordered by estimate stamp.
// 2. ATE: least-squares alignment gt_from_estimate of the associated estimate positions onto
//    the ground-truth positions (Horn / Umeyama via FitRigid: SE(3), or Sim(3) when with_scale),
//    then per-pose translational error |p_gt - T p_est| (m). Also the rotational error of the
//    aligned orientations (deg), which evaluate_ate.py does not report. When the positions are
//    degenerate (all equal or collinear: rotation undetermined) the alignment falls back to a
//    translation (centroid) and alignment_status says so.
// 3. RPE over the associated sequence (TUM evaluate_rpe.py with fixed delta): for each pair
//    (k, m), error = (E_k^-1 E_m) (G_k^-1 G_m)^-1 (the script's ominus form), its translation norm
//    (m) and rotation angle (deg). Pairs: delta in frames, m = k + delta (in the associated
//    sequence); delta in seconds, m = the associated pose whose stamp is nearest to t_k + delta,
//    kept when m > k and |t_m - (t_k + delta)| <= rpe_time_tolerance_s (evaluate_rpe.py instead
//    drops every pair whose partner is the last pose). RPE is invariant to a rigid motion of
//    either trajectory's world frame, so it needs no alignment.
// Statistics as numpy: rmse, mean, median (mean of the middle two for an even count), std
// (population, ddof = 0), min, max.
// Thread safe (pure functions). Throws InputError("trajectory evaluation", reason) when fewer
// than 3 poses associate (ATE), and ConfigError from options.Check().
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"
#include "pipeline/io/tum_trajectory.h"

namespace recon {

struct TrajectoryMetricsOptions {
  double max_dt_s = 0.02;             // association tolerance |t_est - (t_gt + offset)| < this, s; > 0
  double offset_s = 0.0;              // time offset added to the ground-truth stamps, s
  bool with_scale = false;            // ATE alignment in Sim(3) (monocular-style) instead of SE(3)
  int rpe_delta_frames = 1;           // RPE delta in frames (associated sequence); >= 1
  double rpe_delta_s = 1.0;           // RPE delta in seconds; > 0
  double rpe_time_tolerance_s = 0.1;  // seconds-delta partner must lie this close to t + delta, s; > 0
  // Throws ConfigError naming "eval.<field>" and the value.
  void Check() const;
};

struct ErrorStats {
  int count = 0;
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0;  // unit of the quantity
};
ErrorStats ComputeErrorStats(const std::vector<double>& values);  // all zero for an empty input

struct AteResult {
  std::string alignment = "se3";        // "se3" | "sim3"
  std::string alignment_status = "ok";  // "ok" | "degenerate_rotation_from_orientations" (positions
                                        // collinear: rotation from the orientations, see ComputeAte)
  Rigid3d gt_from_estimate;             // the alignment (rotation, translation applied after scaling)
  double scale = 1.0;                   // Sim(3) scale (1 for SE(3))
  ErrorStats trans_m;                   // translational error, m
  ErrorStats rot_deg;                   // rotational error after alignment, deg
  // Per associated pose, in association order (by estimate stamp):
  std::vector<size_t> estimate_index, ground_truth_index;  // indices into the inputs
  std::vector<double> stamp_s;                             // estimate stamps, s
  std::vector<double> trans_error_m;
  std::vector<double> rot_error_deg;
  std::vector<Eigen::Vector3d> estimate_aligned_m;  // scale * R p_est + t, in the ground-truth world frame
  std::vector<Eigen::Vector3d> ground_truth_m;
  size_t worst = 0;  // association position of the largest translational error
};

struct RpeWorstPair {
  size_t estimate_index_0 = 0, estimate_index_1 = 0;  // indices into the estimate input
  double stamp_est_0_s = 0, stamp_est_1_s = 0, stamp_gt_0_s = 0, stamp_gt_1_s = 0;
  double trans_error_m = 0, rot_error_deg = 0;
};

struct RpeResult {
  std::string delta_unit;  // "frames" | "s"
  double delta = 0;
  int num_pairs = 0;
  ErrorStats trans_m;  // m
  ErrorStats rot_deg;  // deg
  RpeWorstPair worst;  // the pair with the largest translational error
};

struct TrajectoryEvaluation {
  int num_estimate = 0, num_ground_truth = 0, num_associated = 0;
  double max_dt_s = 0.02;
  AteResult ate;
  RpeResult rpe_frames;   // delta = rpe_delta_frames
  RpeResult rpe_seconds;  // delta = rpe_delta_s
};

// Position in stamps_s (ascending, seconds) of the stamp nearest to t_s when it lies within
// tolerance_s (|stamp - t_s| <= tolerance_s); on a tie the earlier stamp. nullopt when stamps_s is
// empty or no stamp is close enough.
std::optional<size_t> NearestStamp(const std::vector<double>& stamps_s, double t_s, double tolerance_s);

// (estimate index, ground-truth index) pairs, ordered by estimate stamp (ties by index).
std::vector<std::pair<size_t, size_t>> AssociatePoses(const std::vector<StampedPose>& estimate,
                                                      const std::vector<StampedPose>& ground_truth, double max_dt_s,
                                                      double offset_s = 0.0);

// On associated pairs (as AssociatePoses returns). Throws InputError when fewer than 3 pairs.
AteResult ComputeAte(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                     const std::vector<std::pair<size_t, size_t>>& associations, bool with_scale = false);
// delta_unit "frames" (delta a positive integer) or "s"; fewer than 2 pairs give num_pairs = 0
// and zero statistics. time_tolerance_s applies to "s" only.
RpeResult ComputeRpe(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                     const std::vector<std::pair<size_t, size_t>>& associations, const std::string& delta_unit,
                     double delta, double time_tolerance_s = 0.1);

// Association + ATE + RPE (frames and seconds).
TrajectoryEvaluation EvaluateTrajectory(const std::vector<StampedPose>& estimate,
                                        const std::vector<StampedPose>& ground_truth,
                                        const TrajectoryMetricsOptions& options = {});

// JSON object (UTF-8, no trailing newline) with keys num_estimate, num_ground_truth,
// num_associated, max_dt_s, ate {alignment, alignment_status, scale, trans_m {count, rmse, mean,
// median, std, min, max}, rot_deg {...}, worst {estimate_index, ground_truth_index, stamp_s,
// trans_error_m}}, rpe_frames and rpe_seconds {delta, delta_unit, num_pairs, trans_m {...},
// rot_deg {...}, worst {estimate_index_0, estimate_index_1, stamp_est_0_s, stamp_est_1_s,
// stamp_gt_0_s, stamp_gt_1_s, trans_error_m, rot_error_deg}}. Stamps "%.6f", other numbers "%.9g";
// non-finite numbers are written null.
std::string TrajectoryEvaluationToJson(const TrajectoryEvaluation& e);
// Fixed-width text table: one row per metric (ATE trans/rot, RPE frames trans/rot, RPE s trans/rot)
// with n, rmse, mean, median, std, min, max; ends with a newline.
std::string TrajectoryEvaluationToText(const TrajectoryEvaluation& e);

template <class V> void Visit(V& v, TrajectoryMetricsOptions& o) {
  v("max_dt_s", o.max_dt_s, "s", "estimate/ground-truth association tolerance (TUM: 0.02)", Positive());
  v("offset_s", o.offset_s, "s", "time offset added to the ground-truth stamps");
  v("with_scale", o.with_scale, "", "align in Sim(3) instead of SE(3)");
  v("rpe_delta_frames", o.rpe_delta_frames, "frames", "RPE delta in frames", Min(1));
  v("rpe_delta_s", o.rpe_delta_s, "s", "RPE delta in seconds", Positive());
  v("rpe_time_tolerance_s", o.rpe_time_tolerance_s, "s", "partner of t + delta must be this close", Positive());
}

}  // namespace recon
