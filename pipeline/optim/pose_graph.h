// Pose-graph optimisation (global relaxation, seed 001 "global matching": all poses at once,
// so a loop-closing error is spread over the whole loop instead of piling up at its end).
//
// State: one world_from_cam per frame, parameterised as translation + Eigen quaternion
// (ceres::EigenQuaternionManifold). The pose of the first frame of the optimised component is
// held fixed (gauge).
//
// Edge residual (the same error g2o's EDGE_SE3:QUAT uses, so information matrices mean the same):
//   delta = j_from_i(measured) * cam_i_from_world * world_from_cam_j      (a j_from_j transform)
//   r     = [ delta.translation (x, y, z, metres) ; 2 * delta.rotation.vec() (small-angle, radians) ]
//   chi2  = r^T * information * r
// i.e. information ordering is translation (x, y, z) first, then rotation (small-angle rotation
// vector, rad), both expressed in camera j's frame. (g2o's rotation error is the quaternion vector
// part, half the angle: g2o.h converts between the two exactly.)
//
// Outlier loop closures (kind kLoop only; odometry edges are trusted):
//  - robust loss ("huber" | "cauchy" | "none") on loop edges (optionally on all edges), scale in
//    units of sqrt(chi2) (a Mahalanobis distance);
//  - "switchable": switchable constraints (Sunderhauf & Protzel, IROS 2012): one switch variable
//    s in [0, 1] per loop edge multiplies its residual; a prior switch_prior_weight * (1 - s)^2
//    pulls s to 1. With switch_warm_start a first solve holds every s at 1 (robust loss only), so
//    the drift is spread before the switches are released (released at once, a correct loop with
//    a large initial drift error is switched off). Edges ending with s < switch_inactive_below are
//    reported inactive and (with resolve_without_inactive) removed before a final solve, so they
//    have no influence at all.
//  - "prune": solve; then per round reject the loop edges with chi2 > prune_chi2_threshold,
//    restore rejected ones whose chi2 at the current poses is back under it, and re-solve; at
//    most max_prune_rounds rounds, stopping when nothing changes.
// Measured (tests/unit/optim_pose_graph_test.cc, 40-80 frames, biased odometry): both variants
// reject 1 m / 30 deg wrong loops and keep the ATE of the graph without them; either may lose
// one correct loop of ten when the odometry information is overconfident.
//
// Connectivity: only the largest connected component of the graph (ties: the one holding the
// smallest frame id) is optimised. Frames outside it keep their initial pose and are flagged;
// edges touching them are reported inactive. If pruning disconnects frames, they are flagged too.
//
// Determinism: same inputs and options give bit-identical outputs, for any num_threads unless
// allow_thread_nondeterminism is set (tests/unit/optim_pose_graph_test.cc checks 1 vs 2 threads
// byte-equal; Ceres itself with 2 threads is not, see that option).
// Thread safety: OptimizePoseGraph is reentrant (no shared state).
// Failure behaviour: bad options throw ConfigError (Check()); malformed edges (frame id out of range,
// i == j, non-finite values, information not symmetric positive semi-definite) throw
// InputError("pose_graph.edges[k]", reason).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"
#include "pipeline/optim/linear_solver.h"

namespace recon {

struct PoseGraphEdge {
  enum Kind : uint8_t { kOdometry = 0, kLoop = 1 };
  frame_id_t i = 0;  // source frame
  frame_id_t j = 0;  // target frame (any i != j; odometry usually i < j)
  Rigid3d j_from_i;  // measured relative pose: p_j = j_from_i * p_i
  // 6x6 information (inverse covariance) of the residual r above: rows/cols 0-2 translation
  // (x, y, z; 1/m^2), 3-5 rotation (small-angle rotation vector; 1/rad^2), in camera j's frame.
  // Symmetric positive semi-definite.
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Identity();
  Kind kind = kOdometry;
};

enum class RobustLoss : uint8_t { kHuber = 0, kCauchy = 1, kNone = 2 };
Choices<RobustLoss> RobustLossChoices();  // "huber" | "cauchy" | "none"
enum class LoopOutlierRejection : uint8_t { kSwitchable = 0, kPrune = 1, kNone = 2 };
Choices<LoopOutlierRejection> LoopOutlierRejectionChoices();  // "switchable" | "prune" | "none"

struct PoseGraphOptions {
  RobustLoss robust_loss = RobustLoss::kHuber;  // loss on loop edges
  double loss_scale = 3.0;                      // robust loss scale, sqrt(chi2) units (Mahalanobis distance); > 0
  bool robust_loss_on_odometry = false;         // also apply the robust loss to odometry edges
  LoopOutlierRejection outlier_rejection = LoopOutlierRejection::kSwitchable;  // loop-edge outlier handling
  // switchable: weight w of the prior w (1 - s)^2 per loop edge; > 0. Switching a loop off costs
  // about w, so w acts as the chi2 a loop's misclosure may reach before it is dropped. The paper's
  // w = 1 switches off correct loops whenever the odometry information is overconfident (it
  // usually is: tests/unit/optim_pose_graph_test.cc); 16.81 = chi2(6) at 99 %.
  double switch_prior_weight = 16.81;
  double switch_inactive_below = 0.5;    // switchable: a loop edge with final s below this is inactive; in (0, 1)
  bool switch_warm_start = true;         // switchable: solve first with every switch held at 1 (robust loss only)
  bool resolve_without_inactive = true;  // switchable: re-solve once with inactive loop edges removed
  double prune_chi2_threshold =
      16.81;                 // prune: loop edges with chi2 above this are disabled (chi2(6) 99% = 16.81); > 0
  int max_prune_rounds = 3;  // prune: maximum disable-and-re-solve rounds; >= 1
  int max_iterations = 100;  // Ceres iterations per solve; >= 1
  int num_threads = 1;       // Ceres threads, used only with allow_thread_nondeterminism; >= 1
  // Ceres adds per-thread partial sums in scheduling order, so with > 1 thread the result can change
  // in its last bits from run to run (seen on 1000 frames). false (default): Ceres runs on 1 thread
  // and the result is bit-identical for any num_threads; true: num_threads are used.
  bool allow_thread_nondeterminism = false;
  // SPARSE_NORMAL_CHOLESKY | DENSE_NORMAL_CHOLESKY | DENSE_QR | CGNR (no Schur type: no landmarks)
  ceres::LinearSolverType linear_solver = ceres::SPARSE_NORMAL_CHOLESKY;
  double function_tolerance = 1e-12;   // Ceres relative cost-change tolerance; > 0
  double gradient_tolerance = 1e-14;   // Ceres max-norm gradient tolerance; > 0
  double parameter_tolerance = 1e-12;  // Ceres relative step tolerance; > 0

  // Throws ConfigError(message, "pose_graph.<field>") naming the violated constraint and value.
  void Check() const;
};

struct PoseGraphEdgeResult {
  double chi2 = 0.0;          // r^T information r at the final poses (switch and loss not applied)
  double switch_value = 1.0;  // final s of a switchable loop edge (1 for other edges)
  bool active = true;         // false: rejected (switched off / pruned) or outside the optimised component
};

struct PoseGraphResult {
  std::vector<Rigid3d> world_from_cam;     // optimised poses, one per input frame (same order)
  std::vector<bool> in_main_component;     // false: frame not in the optimised component (pose = initial)
  std::vector<PoseGraphEdgeResult> edges;  // one per input edge (same order)
  int num_disconnected_frames = 0;         // count of in_main_component == false
  int num_inactive_loop_edges = 0;         // loop edges with active == false among the main component
  int num_solves = 0;                      // Ceres solves run (switchable re-solve, prune rounds)
  int iterations = 0;                      // Ceres iterations summed over the solves
  double initial_cost = 0.0;               // Ceres cost (0.5 sum of squared whitened residuals) before the first solve
  double final_cost = 0.0;                 // Ceres cost after the last solve
  bool converged = false;                  // the last solve terminated with CONVERGENCE
  std::string brief_report;                // one Ceres BriefReport line per solve
  std::string full_report;                 // Ceres FullReport of every solve
};

// initial_world_from_cam: one pose per frame, indexed by frame_id_t. edges: see PoseGraphEdge.
PoseGraphResult OptimizePoseGraph(const std::vector<Rigid3d>& initial_world_from_cam,
                                  const std::vector<PoseGraphEdge>& edges, const PoseGraphOptions& options = {});

// chi2 of one edge at the given poses (the residual defined at the top of this file).
double PoseGraphEdgeChi2(const PoseGraphEdge& edge, const Rigid3d& world_from_cam_i, const Rigid3d& world_from_cam_j);

template <class V> void Visit(V& v, PoseGraphOptions& o) {
  v("robust_loss", o.robust_loss, "", "loss on loop edges", RobustLossChoices());
  v("loss_scale", o.loss_scale, "", "robust loss scale (Mahalanobis distance)", Positive());
  v("robust_loss_on_odometry", o.robust_loss_on_odometry, "", "also on odometry edges");
  v("outlier_rejection", o.outlier_rejection, "", "wrong-loop handling", LoopOutlierRejectionChoices());
  v("switch_prior_weight", o.switch_prior_weight, "", "switchable: weight of the (1 - s)^2 prior", Positive());
  v("switch_inactive_below", o.switch_inactive_below, "", "switchable: s below this = inactive", Range(1e-9, 0.999999));
  v("switch_warm_start", o.switch_warm_start, "", "switchable: first solve with every switch at 1");
  v("resolve_without_inactive", o.resolve_without_inactive, "", "switchable: re-solve without inactive loops");
  v("prune_chi2_threshold", o.prune_chi2_threshold, "", "prune: disable loop edges with chi2 above", Positive());
  v("max_prune_rounds", o.max_prune_rounds, "", "prune: rounds at most", Min(1));
  VisitCeresControls(v, o, "Ceres iterations per solve", PoseGraphLinearSolverChoices());
}

}  // namespace recon
