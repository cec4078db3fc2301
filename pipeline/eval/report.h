// The HTML report of a job (`recon report JOB.yaml`, and the end of `recon run`):
//   <workspace>/report/index.html, metrics.json    one row per session, failures first
//   <workspace>/<session>/report/index.html, metrics.json, *.png
// built from what the stages left on disk (metrics_json.h); the only things drawn here are the
// trajectory's top view (in the plane normal to the up axis chosen from the cameras, see
// ChooseUpAxis) and its error over time with the RMSE line, from the trajectory files. Pages are
// self-contained: images are copied beside them, no network, readable without JavaScript (a
// small inline script only makes the job table sortable). Every number shown in a table is a
// cell with data-key (JSON pointer into the page's metrics.json), data-scale (display unit per
// metrics.json unit) and data-decimals, so a reader can check the page against the JSON.
// Files are written atomically (io/file_util.h). Throws InputError naming a file it cannot read,
// OutputError when a write fails.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/eval/metrics_json.h"
#include "pipeline/io/tum_trajectory.h"

namespace recon {

// The world's up axis of a trajectory, signed (+-1 x, +-2 y, +-3 z; plots.h PlotOptions::up_axis),
// and how it was chosen. Cameras are held upright (camera x level, -y up, however pitched): the
// world axis along which the mean camera -y is largest is the up axis when that mean is >= 0.5
// (pitched up to 60 deg, or rolling) and >= 1.5 times its part along either other axis. Else the
// axis along which the positions spread least is taken (its sign then arbitrary: +).
struct UpAxis {
  int axis = 3;
  std::string reason;  // e.g. "mean camera -y is 0.99 along +z"
};
UpAxis ChooseUpAxis(const std::vector<StampedPose>& poses);
std::string AxisName(int signed_axis);  // "+z", "-y", ...

struct ReportSession {
  std::string name;    // session name
  std::string dir;     // <workspace>/<session>
  std::string source;  // tum | synthetic | ...
};

// Writes <session.dir>/report/ and returns its metrics (also in report/metrics.json).
nlohmann::json WriteSessionReport(const ReportSession& session, const std::vector<ReportStage>& stages);

// Writes every session's report and the job's <workspace>/report/. skipped: sessions of the job
// left out (optional, folder missing), listed on the page.
nlohmann::json WriteJobReport(const std::string& job_name, const std::string& workspace,
                              const std::vector<ReportSession>& sessions, const std::vector<std::string>& skipped,
                              const std::vector<ReportStage>& stages);

}  // namespace recon
