#include "pipeline/optim/graph_consistency.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/core/error.h"

namespace recon {

InformationCalibration CalibrateEdgeInformation(const std::vector<PoseGraphEdge>& edges,
                                                const std::vector<int>& edge_class,
                                                const std::vector<std::string>& class_names,
                                                const PoseGraphResult& pg) {
  RECON_CHECK(edge_class.size() == edges.size() && pg.edges.size() == edges.size());
  InformationCalibration cal;
  for (const std::string& n : class_names) cal.classes.push_back({n});
  int active = 0;
  for (size_t k = 0; k < edges.size(); ++k) {
    if (!pg.edges[k].active) continue;
    RECON_CHECK(edge_class[k] >= 0 && edge_class[k] < static_cast<int>(class_names.size()));
    EdgeClassCalibration& c = cal.classes[edge_class[k]];
    ++c.edges;
    c.chi2 += pg.edges[k].chi2;
    ++active;
  }
  int frames = 0;
  for (bool in : pg.in_main_component) frames += in;
  cal.residual_dof = 6.0 * active - 6.0 * std::max(frames - 1, 0);
  for (EdgeClassCalibration& c : cal.classes) {
    if (c.edges == 0 || cal.residual_dof <= 0) continue;
    c.dof = cal.residual_dof * c.edges / active;
    if (!(c.chi2 > 0)) continue;
    c.scale = c.chi2 / c.dof;
    c.calibrated = true;
  }
  return cal;
}

std::vector<PoseGraphEdge> ScaleInformation(std::vector<PoseGraphEdge> edges, const std::vector<int>& edge_class,
                                            const InformationCalibration& calibration) {
  RECON_CHECK(edge_class.size() == edges.size());
  for (size_t k = 0; k < edges.size(); ++k) edges[k].information /= calibration.classes.at(edge_class[k]).scale;
  return edges;
}

double Chi2Quantile(double k, double p) {
  RECON_CHECK(k > 0 && p > 0.5 && p < 1);
  // z = Phi^-1(p) by bisection on erfc (monotone; 60 halvings reach double precision).
  double lo = 0, hi = 10;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  const double z = 0.5 * (lo + hi), a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}

RefinementCheck CheckRefinement(const std::vector<PoseGraphEdge>& edges, const PoseGraphResult& pg,
                                const std::vector<Rigid3d>& refined_poses, int free_frames,
                                const BundleAdjustmentResult& ba, double quantile) {
  RECON_CHECK(pg.edges.size() == edges.size() && refined_poses.size() == pg.world_from_cam.size());
  RefinementCheck c;
  c.free_frames = free_frames;
  c.observation_cost_before = ba.observation_cost_fixed_poses;
  c.observation_cost_after = ba.observation_cost_after;
  c.reprojection_before_px = ba.reprojection_rmse_fixed_poses_px;
  c.reprojection_after_px = ba.reprojection_rmse_after_px;
  std::vector<std::pair<double, double>> chi2;  // per active edge: at the graph's poses, at the refined ones
  std::vector<size_t> active;
  double worst_increase = -std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < edges.size(); ++k) {
    if (!pg.edges[k].active) continue;
    const PoseGraphEdge& e = edges[k];
    const double before = PoseGraphEdgeChi2(e, pg.world_from_cam[e.i], pg.world_from_cam[e.j]);
    const double after = PoseGraphEdgeChi2(e, refined_poses[e.i], refined_poses[e.j]);
    c.edge_chi2_graph += before;
    c.edge_chi2_refined += after;
    chi2.push_back({before, after});
    if (after - before > worst_increase) {
      worst_increase = after - before;
      c.worst_edge_chi2_graph = before, c.worst_edge_chi2_refined = after;
      c.worst_edge_i = e.i, c.worst_edge_j = e.j;
    }
  }
  if (free_frames <= 0) {
    c.reason = "nothing refined (no free frame)";
    return c;
  }
  const bool bounded = quantile < 1;
  c.bound = bounded ? Chi2Quantile(6.0 * free_frames, quantile) : std::numeric_limits<double>::infinity();
  c.edge_bound = bounded && !chi2.empty()
                     ? Chi2Quantile(6.0, std::pow(quantile, 1.0 / static_cast<double>(chi2.size())))
                     : std::numeric_limits<double>::infinity();
  for (const auto& [before, after] : chi2) c.edges_beyond += after > std::max(before, c.edge_bound);
  const double increase = c.edge_chi2_refined - c.edge_chi2_graph;
  const bool observations_better = c.observation_cost_after <= c.observation_cost_before;
  c.accepted = increase <= c.bound && c.edges_beyond == 0 && observations_better;
  c.reason = fmt::format(
      "edge chi2 {:.1f} -> {:.1f} (increase {:.1f}, {} {:.1f} = chi2({}) at {:.2f}); {} of {} edges above "
      "max(their graph chi2, {:.1f} = chi2(6) at {:.2f}^(1/{})), largest increase edge {}-{} {:.1f} -> {:.1f}; "
      "observation cost {:.1f} -> {:.1f}{} (reprojection RMS {:.3f} -> {:.3f} px)",
      c.edge_chi2_graph, c.edge_chi2_refined, increase, increase <= c.bound ? "within" : "beyond", c.bound,
      6 * free_frames, quantile, c.edges_beyond, chi2.size(), c.edge_bound, quantile, chi2.size(), c.worst_edge_i,
      c.worst_edge_j, c.worst_edge_chi2_graph, c.worst_edge_chi2_refined, c.observation_cost_before,
      c.observation_cost_after, observations_better ? "" : " (worse)", c.reprojection_before_px,
      c.reprojection_after_px);
  return c;
}

}  // namespace recon
