// Field tables of the filters' options (filters.h; config/options.h Visit convention).
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/correspondence/filters.h"

namespace recon {

inline Choices<CentreEstimate> CentreChoices() {
  return Choices<CentreEstimate>({{"mean", CentreEstimate::kMean}, {"median", CentreEstimate::kMedian}});
}
template <class V> void Visit(V& v, AngleFilterOptions& o) {
  v("threshold_deg", o.threshold_deg, "deg", "reject |angle - centre| > max(threshold, std_factor * sigma)",
    Positive());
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

}  // namespace recon
