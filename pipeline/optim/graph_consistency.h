// The pose graph's own consistency: edge information calibrated from the session's residuals, and
// the check that keeps a refinement (bundle adjustment) only when it agrees with the graph.
//
// Calibration: for a correct Gaussian model, the chi2 of the edges at the pose-graph optimum sums
// in expectation to the graph's residual degrees of freedom, dof = 6 * edges - 6 * (frames - 1)
// (over the active edges of the optimised component). Pairwise information from the ICP Hessian
// assumes independent point residuals and is far too confident; the chi2 says by how much. Edges
// are split into classes (the caller's: pairwise fits and loop closures); each class gets its share
// of the dof in proportion to its edge count, and its information is divided by
// scale = chi2_class / dof_class. A class with no edges, or a graph without redundancy (a chain:
// dof <= 0), is not constrained and keeps scale 1 (reported).
//
// Refinement check: under the graph's (calibrated) Gaussian model, moving the poses of m free
// frames away from the optimum by a step the graph cannot tell from noise raises the edge chi2 by a
// chi2(6 m) variable. That sum alone lets a systematic bend through: a move concentrated on a few
// edges (biased tracks pulling one part of the trajectory) can stay under the chi2(6 m) bound while
// contradicting those edges by tens of sigma. So each edge is tested too: at a plausible truth an
// edge's chi2 is a chi2(6) variable, so no active edge may end above
// max(its chi2 at the graph's optimum, Chi2Quantile(6, quantile^(1/E))) (E active edges, Sidak:
// the quantile for all edges at once). A refinement is kept when both hold (quantile default
// 0.99) and the refinement's own error went down (bundle adjustment's robust observation cost,
// measured against the landmarks fitted at the graph's poses: BundleAdjustmentOptions::
// structure_first); otherwise the graph's poses are kept. No ground truth is used.
// Thread safe (pure functions).
#pragma once

#include <string>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/optim/bundle_adjustment.h"
#include "pipeline/optim/pose_graph.h"

namespace recon {

struct EdgeClassCalibration {
  std::string name;
  int edges = 0;            // active edges of the class in the optimised component
  double chi2 = 0.0;        // their chi2 sum at the pose-graph optimum (stated information)
  double dof = 0.0;         // the class's share of the residual dof
  double scale = 1.0;       // information divisor (chi2 / dof when calibrated, else 1)
  bool calibrated = false;  // false: no edges or no redundancy (scale 1)
  double ChiPerDof() const { return dof > 0 ? chi2 / dof : 0.0; }
};

struct InformationCalibration {
  double residual_dof = 0.0;  // 6 * active edges - 6 * (frames in the component - 1)
  std::vector<EdgeClassCalibration> classes;
};

// edge_class[k] in [0, class_names.size()) per edge; pg solved over these edges.
InformationCalibration CalibrateEdgeInformation(const std::vector<PoseGraphEdge>& edges,
                                                const std::vector<int>& edge_class,
                                                const std::vector<std::string>& class_names, const PoseGraphResult& pg);

// The edges with their class's information divided by its scale.
std::vector<PoseGraphEdge> ScaleInformation(std::vector<PoseGraphEdge> edges, const std::vector<int>& edge_class,
                                            const InformationCalibration& calibration);

// Upper quantile of chi2(k), Wilson-Hilferty approximation (within 1% for k >= 3); k > 0, p in (0.5, 1).
double Chi2Quantile(double k, double p);

struct RefinementCheck {
  double edge_chi2_graph = 0.0;          // active edges' chi2 at the pose-graph poses
  double edge_chi2_refined = 0.0;        // the same at the refined poses
  double bound = 0.0;                    // Chi2Quantile(6 * free_frames, quantile) for the increase
  int free_frames = 0;                   // frames the refinement could move
  double edge_bound = 0.0;               // Chi2Quantile(6, quantile^(1/E)): one edge's chi2 at a plausible truth
  int edges_beyond = 0;                  // active edges the refinement took above max(graph chi2, edge_bound)
  double worst_edge_chi2_graph = 0.0;    // the edge with the largest chi2 increase: at the graph's poses
  double worst_edge_chi2_refined = 0.0;  // and at the refined poses
  frame_id_t worst_edge_i = 0, worst_edge_j = 0;
  double observation_cost_before = 0.0;  // ba.observation_cost_fixed_poses
  double observation_cost_after = 0.0;
  double reprojection_before_px = 0.0;  // ba.reprojection_rmse_fixed_poses_px (reported, not decisive)
  double reprojection_after_px = 0.0;
  bool accepted = false;
  std::string reason;  // one line: why kept or rejected
};

// graph_poses: pg.world_from_cam; refined_poses: by frame id; free_frames: frames the refinement
// moved (excluding its fixed anchor); ba: the refinement's result (its observation cost and RMS). Edges: the
// (calibrated) edges pg was solved with. quantile >= 1: no bound (kept whenever the reprojection error went down).
RefinementCheck CheckRefinement(const std::vector<PoseGraphEdge>& edges, const PoseGraphResult& pg,
                                const std::vector<Rigid3d>& refined_poses, int free_frames,
                                const BundleAdjustmentResult& ba, double quantile = 0.99);

}  // namespace recon
