// PNG plots drawn with OpenCV only (no Python, no matplotlib): trajectory top view and error over
// time, for report/.
//
// Top view: the two world axes with the largest extent of the plotted points (ground truth and
// estimate together), drawn with equal scale; the lower-index axis is horizontal (so x-y for a
// z-up motion-capture world like TUM's, x-z for a y-down camera-style world). Ground truth black,
// estimate blue, start marked by a circle; axis labels name the axes ("x [m]", "z [m]").
// Error over time: time since the first stamp (s) against the error (m), y from 0.
// Both have ticks at 1/2/5 x 10^k steps, a light grid, a legend and an optional title.
// Files are written atomically (encoded in memory, then temp file + rename, io/file_util.h);
// throws InputError(path, reason) on empty or mismatched input or a write failure,
// ConfigError from options.Check(). Thread safe.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/eval/trajectory_metrics.h"

namespace recon {

struct PlotOptions {
  int width_px = 800;   // image width, px; >= 200
  int height_px = 600;  // image height, px; >= 150
  std::string title;    // drawn at the top when non-empty (ASCII)
  // Top view: the world axis that points at the viewer, signed (+-1 x, +-2 y, +-3 z), so the plot
  // is the true view from above when it is the up axis; 0: the axis of least extent (unsigned).
  int up_axis = 0;
  // Error plot: a dashed horizontal line at this value (e.g. the RMSE) when finite, named in the legend.
  double reference_line = std::numeric_limits<double>::quiet_NaN();
  std::string reference_label = "RMSE";
  std::string reference_unit;  // after the line's value in the legend when non-empty ("cm")
  // Throws ConfigError naming "plot.<field>" and the value.
  void Check() const;
};

// The (horizontal, vertical) axis indices (0 = x, 1 = y, 2 = z) the top view uses.
std::pair<int, int> TopViewAxes(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b);

// The (horizontal, vertical) axes of the view from the signed axis up (+-1, +-2, +-3): right-handed,
// horizontal x vertical = up, so the picture is not mirrored.
std::pair<int, int> AxesViewedFrom(int up_axis);

// Positions in metres, same world frame (e.g. AteResult::ground_truth_m / estimate_aligned_m).
void WriteTrajectoryTopViewPng(const std::string& path, const std::vector<Eigen::Vector3d>& ground_truth_m,
                               const std::vector<Eigen::Vector3d>& estimate_m, const PlotOptions& options = {});

// time_s and error_m of equal, non-zero length; time_s non-decreasing.
void WriteErrorOverTimePng(const std::string& path, const std::vector<double>& time_s,
                           const std::vector<double>& error_m, const PlotOptions& options = {},
                           const std::string& error_label = "ATE [m]");

// Both plots of an ATE result: top view and translational error over time.
void WriteAtePlots(const AteResult& ate, const std::string& top_view_path, const std::string& error_path,
                   const PlotOptions& options = {});

}  // namespace recon
