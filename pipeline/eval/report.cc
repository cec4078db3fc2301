#include "pipeline/eval/report.h"

#include <dirent.h>
#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <tuple>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/eval/evaluation_artifacts.h"
#include "pipeline/eval/plots.h"
#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

using nlohmann::json;

constexpr int kMaxPictures = 4;  // correspondence pictures shown per session
constexpr int kMaxLoopRows = 25;
// Upright cameras: mean camera -y at least this much along the up axis (pitched up to 60 deg).
constexpr double kMinUpright = 0.5;
// ... and this many times more than along either other axis (a clear direction, not a diagonal).
constexpr double kMinDominance = 1.5;

std::string Esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

// A table cell of a metric: its value times scale with that many decimals, "–" when null.
std::string Cell(const json& metrics, const std::string& pointer, double scale = 1, int decimals = 0) {
  const json v = MetricAt(metrics, pointer);
  std::string attrs =
      fmt::format(" data-key=\"{}\" data-scale=\"{}\" data-decimals=\"{}\"", Esc(pointer), scale, decimals);
  if (!v.is_number()) return "<td class=\"num\"" + attrs + " data-value=\"\">&ndash;</td>";
  const double x = v.get<double>() * scale;
  return fmt::format("<td class=\"num\"{} data-value=\"{:.9g}\">{:.{}f}</td>", attrs, x, x, decimals);
}

std::string TextCell(const std::string& text, const std::string& css = "") {
  return "<td" + (css.empty() ? "" : " class=\"" + css + "\"") + " data-value=\"" + Esc(text) + "\">" + Esc(text) +
         "</td>";
}

const char* kStyle = R"(<style>
body{font-family:sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}
th,td{border:1px solid #bbb;padding:3px 7px}
th{background:#eee;text-align:left}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.failed{background:#fdd}
.partial,.notrun{background:#ffe9b3}
.complete{background:#dfd}
figure{display:inline-block;margin:0 1em 1em 0;vertical-align:top}
figcaption{font-size:90%;color:#444}
img{max-width:min(100%,820px);border:1px solid #ccc}
.note{color:#555;font-size:90%}
</style>
)";

// Sorting for the job table when scripts run; the page reads the same without it.
const char* kSortScript = R"(<script>
document.querySelectorAll('table.sortable th').forEach(function(th, col) {
  th.style.cursor = 'pointer';
  th.addEventListener('click', function() {
    var body = th.closest('table').tBodies[0], rows = Array.from(body.rows);
    var dir = th.dataset.dir === 'asc' ? -1 : 1; th.dataset.dir = dir > 0 ? 'asc' : 'desc';
    rows.sort(function(a, b) {
      var x = a.cells[col].dataset.value, y = b.cells[col].dataset.value;
      var nx = parseFloat(x), ny = parseFloat(y);
      if (!isNaN(nx) && !isNaN(ny)) return dir * (nx - ny);
      if (x === '') return 1; if (y === '') return -1;
      return dir * x.localeCompare(y);
    });
    rows.forEach(function(r) { body.appendChild(r); });
  });
});
</script>
)";

std::string PageHead(const std::string& title) {
  return "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + Esc(title) + "</title>\n" +
         kStyle + "</head><body>\n<h1>" + Esc(title) + "</h1>\n";
}

std::string StatusCss(const std::string& status) {
  return status == "complete" ? "complete" : status == "not run" ? "notrun" : status;
}

std::vector<std::string> ListDir(const std::string& dir, const std::string& suffix) {
  std::vector<std::string> names;
  if (DIR* d = opendir(dir.c_str())) {
    while (const dirent* e = readdir(d)) {
      const std::string n = e->d_name;
      if (n.size() > suffix.size() && n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0)
        names.push_back(n);
    }
    closedir(d);
  }
  std::sort(names.begin(), names.end());
  return names;
}

// Copies src to <report_dir>/name when it exists; returns whether it did.
bool CopyBeside(const std::string& src, const std::string& report_dir, const std::string& name) {
  if (!FileExists(src)) return false;
  const std::vector<uint8_t> bytes = ReadFileBytes(src);
  WriteFileAtomic(JoinPath(report_dir, name), bytes.data(), bytes.size());
  return true;
}

std::string Figure(const std::string& file, const std::string& caption) {
  return "<figure><img src=\"" + Esc(file) + "\" alt=\"" + Esc(caption) + "\"><figcaption>" + Esc(caption) +
         "</figcaption></figure>\n";
}

// The trajectory plotted in the report (refined, else odometry) against the reference, evaluated
// with the settings its stage's metrics.json records.
struct TrajectoryPlot {
  std::string written;  // "" when nothing was drawn
  std::string which;    // "final (refined)" or "odometry"
  UpAxis up;
  double rmse_m = NAN;
};

TrajectoryPlot DrawTrajectory(const std::string& session_dir, const json& stages_by_name, const std::string& out_dir,
                              json* top_view) {
  TrajectoryPlot p;
  std::string traj, metrics;
  const std::string refined = JoinPath(session_dir, stages_by_name.value("refine_bundle", ""));
  const std::string pairwise = JoinPath(session_dir, stages_by_name.value("align_pairs", ""));
  if (stages_by_name.contains("refine_bundle") && FileExists(JoinPath(refined, "manifest.yaml"))) {
    traj = JoinPath(refined, "trajectory.tum"), metrics = JoinPath(refined, "metrics.json");
    p.which = "final (refined)";
  } else if (stages_by_name.contains("align_pairs") && FileExists(JoinPath(pairwise, "manifest.yaml"))) {
    traj = JoinPath(pairwise, "trajectory.tum"), metrics = JoinPath(pairwise, "metrics.json");
    p.which = "odometry";
  } else {
    return p;
  }
  const std::vector<StampedPose> est = ReadTumTrajectory(traj);
  std::optional<std::vector<StampedPose>> ref;
  const std::string frames_dir = JoinPath(session_dir, stages_by_name.value("extract_frames", ""));
  if (stages_by_name.contains("extract_frames") && FileExists(JoinPath(frames_dir, "manifest.yaml")))
    ref = ReadListedReference(frames_dir);
  p.up = ChooseUpAxis(ref && !ref->empty() ? *ref : est);
  PlotOptions top;
  top.up_axis = p.up.axis;
  std::vector<Eigen::Vector3d> gt_m, est_m;
  std::optional<AteResult> ate;
  if (ref && FileExists(metrics)) {
    json j = json::parse(ReadFileToString(metrics));
    if (j.contains("final")) j = j["final"];
    TrajectoryMetricsOptions o;
    o.max_dt_s = j.value("max_dt_s", o.max_dt_s);
    o.with_scale = j.contains("ate") && j["ate"].value("alignment", "se3") == "sim3";
    try {
      ate = EvaluateTrajectory(est, *ref, o).ate;
      gt_m = ate->ground_truth_m, est_m = ate->estimate_aligned_m;
    } catch (const InputError&) {
      ate.reset();  // too few associated poses: the estimate alone
    }
  }
  if (!ate)
    for (const StampedPose& s : est) est_m.push_back(s.world_from_cam.translation);
  if (est_m.empty()) return p;
  top.title = "top view, " + p.which + " (up " + AxisName(p.up.axis) + ")";
  WriteTrajectoryTopViewPng(JoinPath(out_dir, "trajectory_top.png"), gt_m, est_m, top);
  p.written = "trajectory_top.png";
  (*top_view) = {{"trajectory", p.which}, {"up_axis", AxisName(p.up.axis)}, {"chosen_by", p.up.reason}};
  if (ate) {
    // In cm, as the tables.
    PlotOptions err;
    err.reference_line = 100 * ate->trans_m.rmse;
    err.reference_unit = "cm";
    err.title = "ATE over time, " + p.which;
    std::vector<double> error_cm;
    for (double e : ate->trans_error_m) error_cm.push_back(100 * e);
    WriteErrorOverTimePng(JoinPath(out_dir, "ate_error.png"), ate->stamp_s, error_cm, err, "ATE [cm]");
    p.rmse_m = ate->trans_m.rmse;
  }
  return p;
}

std::string TrajectoryTable(const json& m) {
  std::string h =
      "<table><thead><tr><th>trajectory</th><th>poses associated</th><th>ATE RMSE [cm]</th><th>ATE mean "
      "[cm]</th><th>ATE max [cm]</th><th>ATE rot RMSE [deg]</th><th>RPE 1 frame [cm]</th><th>RPE 1 frame "
      "[deg]</th><th>RPE 1 s [cm]</th><th>RPE 1 s [deg]</th></tr></thead><tbody>\n";
  for (const char* k : {"odometry", "pose_graph", "final"}) {
    const std::string b = std::string("/trajectory/") + k + "/";
    h += "<tr>" + TextCell(k) + Cell(m, b + "num_associated") + Cell(m, b + "ate_rmse_m", 100, 3) +
         Cell(m, b + "ate_mean_m", 100, 3) + Cell(m, b + "ate_max_m", 100, 3) + Cell(m, b + "ate_rot_rmse_deg", 1, 3) +
         Cell(m, b + "rpe_frames_trans_rmse_m", 100, 2) + Cell(m, b + "rpe_frames_rot_rmse_deg", 1, 3) +
         Cell(m, b + "rpe_s_trans_rmse_m", 100, 2) + Cell(m, b + "rpe_s_rot_rmse_deg", 1, 3) + "</tr>\n";
  }
  return h + "</tbody></table>\n";
}

std::string SummaryTable(const json& m) {
  std::string h = "<table><tbody>\n";
  const std::pair<const char*, const char*> rows[] = {
      {"frames listed", "/frames/listed"},
      {"frames extracted", "/frames/extracted"},
      {"frames failed", "/frames/failed"},
      {"frames with a reference pose", "/frames/with_reference_pose"},
      {"pairs", "/pairs/total"},
      {"pairs failed in matching", "/pairs/failed_matching"},
      {"pairs failed in alignment", "/pairs/failed_alignment"},
      {"pairs rescued by ICP", "/pairs/rescued_by_icp"},
      {"loop candidates", "/loops/candidates"},
      {"loops accepted", "/loops/accepted"},
      {"loops active after the pose graph", "/loops/active"},
      {"map points", "/map/points"},
      {"map voxels", "/map/voxels"},
      {"frames fused", "/map/frames_fused"},
  };
  for (const auto& [label, key] : rows) h += std::string("<tr><th>") + label + "</th>" + Cell(m, key) + "</tr>\n";
  h += "<tr><th>voxel size [cm]</th>" + Cell(m, "/map/voxel_size_m", 100, 1) + "</tr>\n";
  return h + "</tbody></table>\n";
}

std::string FilterTable(const json& m) {
  if (m["filters"].empty())
    return "<p class=\"note\">no correspondence statistics (filter_correspondences not run)</p>\n";
  std::string h = "<table><thead><tr><th>step</th><th>matches left (all pairs)</th></tr></thead><tbody>\n";
  for (size_t k = 0; k < m["filters"].size(); ++k)
    h += "<tr>" + TextCell(m["filters"][k]["step"].get<std::string>()) +
         Cell(m, "/filters/" + std::to_string(k) + "/matches") + "</tr>\n";
  h += "</tbody></table>\n<table><tbody>\n";
  h += "<tr><th>true inliers (reference poses)</th>" + Cell(m, "/quality/true_inliers") + "</tr>\n";
  h += "<tr><th>kept, true</th>" + Cell(m, "/quality/kept_true") + "</tr>\n";
  h += "<tr><th>kept, false</th>" + Cell(m, "/quality/kept_false") + "</tr>\n";
  h += "<tr><th>precision of the kept set [%]</th>" + Cell(m, "/quality/precision", 100, 2) + "</tr>\n";
  return h + "</tbody></table>\n";
}

std::string TimingTable(const json& m) {
  std::string h = "<table><thead><tr><th>stage</th><th>total [s]</th><th>steps [s]</th></tr></thead><tbody>\n";
  for (size_t k = 0; k < m["stages"].size(); ++k) {
    const json& s = m["stages"][k];
    std::string steps;
    for (const auto& [name, v] : s["timings_s"].items())
      if (name != "total") steps += fmt::format("{}{} {:.3f}", steps.empty() ? "" : ", ", name, v.get<double>());
    h += "<tr>" + TextCell(s["name"].get<std::string>() + (s["complete"].get<bool>() ? "" : " (not complete)")) +
         Cell(m, "/stages/" + std::to_string(k) + "/total_s", 1, 3) + "<td>" + Esc(steps) + "</td></tr>\n";
  }
  h += "<tr><th>all stages</th>" + Cell(m, "/total_s", 1, 3) + "<td></td></tr>\n";
  return h + "</tbody></table>\n";
}

// Accepted loops of loops.tsv: query, candidate, score S, inliers, RMSE, switch, active, true error.
std::string LoopTable(const std::string& loops_tsv) {
  if (!FileExists(loops_tsv)) return "<p class=\"note\">no loop detection (refine_bundle not run)</p>\n";
  std::istringstream in(ReadFileToString(loops_tsv));
  std::vector<std::string> head;
  std::string line;
  std::vector<std::vector<std::string>> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line[0] == '#' ? line.substr(2) : line);
    for (std::string c; std::getline(ss, c, '\t');) cells.push_back(c);
    if (line[0] == '#') {
      head = cells;
    } else if (!head.empty() && cells.size() == head.size()) {
      rows.push_back(cells);
    }
  }
  auto col = [&](const std::string& n) { return std::find(head.begin(), head.end(), n) - head.begin(); };
  const size_t decision = col("decision");
  const std::vector<std::string> shown = {"query",         "candidate", "similarity", "score",       "inliers",
                                          "inlier_rmse_m", "switch",    "active",     "ref_error_m", "ref_error_deg"};
  const std::map<std::string, std::string> label = {{"inlier_rmse_m", "inlier RMSE [m]"},
                                                    {"switch", "switch weight"},
                                                    {"active", "active after the pose graph"},
                                                    {"ref_error_m", "error vs ground truth [m]"},
                                                    {"ref_error_deg", "error vs ground truth [deg]"}};
  std::string h = "<table><thead><tr>";
  for (const auto& n : shown)
    if (static_cast<size_t>(col(n)) < head.size()) h += "<th>" + (label.count(n) ? label.at(n) : n) + "</th>";
  h += "</tr></thead><tbody>\n";
  int accepted = 0;
  for (const auto& r : rows) {
    if (decision >= head.size() || r[decision] != "accept") continue;
    if (++accepted > kMaxLoopRows) continue;
    h += "<tr>";
    for (const auto& n : shown)
      if (const size_t c = col(n); c < head.size()) h += "<td class=\"num\">" + Esc(r[c]) + "</td>";
    h += "</tr>\n";
  }
  h += "</tbody></table>\n";
  if (accepted > kMaxLoopRows)
    h += fmt::format("<p class=\"note\">{} more accepted loops in loops.tsv</p>\n", accepted - kMaxLoopRows);
  if (accepted == 0) h = "<p class=\"note\">no loop accepted</p>\n";
  return h;
}

std::string SensorSection(const std::string& resolved_yaml) {
  if (!FileExists(resolved_yaml)) return "";
  try {
    const YAML::Node s = YAML::LoadFile(resolved_yaml)["sessions"][0];
    std::string h = "<table><tbody>\n";
    for (const char* group : {"sensor_timing", "sensor_noise"})
      if (s[group] && s[group].IsMap())
        for (const auto& kv : s[group])
          h += "<tr><th>" + Esc(std::string(group) + "." + kv.first.as<std::string>()) + "</th><td class=\"num\">" +
               Esc(kv.second.as<std::string>()) + "</td></tr>\n";
    return h + "</tbody></table>\n";
  } catch (const YAML::Exception& e) {
    throw InputError(resolved_yaml, std::string("not valid YAML: ") + e.what());
  }
}

// "exit 3: <message>" or "exit 1 in stage align_pairs" (metrics.json's error).
std::string ErrorText(const json& e) {
  std::string t = "exit " + std::to_string(e["exit_code"].get<int>());
  if (!e["stage"].is_null()) t += " in stage " + e["stage"].get<std::string>();
  if (!e["message"].get<std::string>().empty()) t += ": " + e["message"].get<std::string>();
  return t;
}

// Failed sessions first, then those not complete, then the complete ones.
int StatusRank(const json& session) {
  const std::string s = session["status"];
  return s == "failed" ? 0 : s == "complete" ? 2 : 1;
}

// 40_pairwise/sensor_estimate.yaml as metrics.json holds it: value +- sigma per parameter, readouts in ms.
std::string SensorEstimateTable(const json& m) {
  if (m["sensor"].is_null()) return "<p class=\"note\">no sensor estimate (align_pairs not run)</p>\n";
  std::string h =
      "<table><thead><tr><th>parameter</th><th>value</th><th>&plusmn; sigma</th><th>unit</th><th>estimated</th>"
      "<th>note</th></tr></thead><tbody>\n";
  const std::tuple<const char*, const char*, double, int> rows[] = {
      {"colour readout", "colour_readout_s", 1000, 2},
      {"depth readout", "depth_readout_s", 1000, 2},
      {"depth noise coefficient (sigma_z = c z^2)", "depth_sigma_coeff_per_m", 1, 6},
  };
  for (const auto& [label, key, scale, decimals] : rows) {
    const std::string b = std::string("/sensor/") + key + "/";
    const json& p = m["sensor"][key];
    h += std::string("<tr><th>") + label + "</th>" + Cell(m, b + "value", scale, decimals) +
         Cell(m, b + "sigma", scale, decimals) + TextCell(scale == 1000 ? "ms" : p.value("unit", "")) +
         TextCell(p.value("estimated", false) ? "yes" : "no") + TextCell(p.value("note", "")) + "</tr>\n";
  }
  h += "<tr><th>correspondences used</th>" + Cell(m, "/sensor/correspondences") +
       "<td></td><td></td><td></td><td></td></tr>\n";
  return h + "</tbody></table>\n";
}

// "000012_000013.png" -> "frames 12 and 13".
std::string PairCaption(const std::string& file) {
  const size_t us = file.find('_');
  if (us == std::string::npos) return file;
  return fmt::format("frames {} and {}", std::atoll(file.substr(0, us).c_str()), std::atoll(file.c_str() + us + 1));
}

}  // namespace

std::string AxisName(int a) { return std::string(a < 0 ? "-" : "+") + "xyz"[std::abs(a) - 1]; }

UpAxis ChooseUpAxis(const std::vector<StampedPose>& poses) {
  UpAxis out;
  // Per world axis: the mean of camera -y along it (signed).
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const StampedPose& p : poses) up -= p.world_from_cam.R().col(1);
  if (!poses.empty()) {
    up /= double(poses.size());
    int k = 0;
    up.cwiseAbs().maxCoeff(&k);
    const double next = std::max(std::abs(up((k + 1) % 3)), std::abs(up((k + 2) % 3)));
    if (std::abs(up(k)) >= kMinUpright && std::abs(up(k)) >= kMinDominance * next) {
      out.axis = (up(k) > 0 ? 1 : -1) * (k + 1);
      out.reason = fmt::format(
          "the cameras' mean up direction (camera -y, averaged over the poses) is {:.2f} along {} and at most {:.2f} "
          "along the other axes",
          std::abs(up(k)), AxisName(out.axis), next);
      return out;
    }
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (const StampedPose& p : poses) {
    lo = lo.cwiseMin(p.world_from_cam.translation);
    hi = hi.cwiseMax(p.world_from_cam.translation);
  }
  int k = 2;
  if (!poses.empty()) (hi - lo).minCoeff(&k);
  out.axis = k + 1;
  out.reason = fmt::format(
      "the cameras' mean up direction (camera -y) is {:.2f} {:.2f} {:.2f} along x y z, no clear world axis: the axis "
      "of least position spread (its sign arbitrary)",
      up(0), up(1), up(2));
  return out;
}

json WriteSessionReport(const ReportSession& session, const std::vector<ReportStage>& stages) {
  json m = SessionMetrics(session.dir, session.name, stages);
  m["source"] = session.source;
  const std::string out = JoinPath(session.dir, "report");
  MakeDirs(out);
  json folder_of = json::object();
  for (const ReportStage& s : stages) folder_of[s.name] = s.folder;
  auto dir_of = [&](const char* stage) {
    return folder_of.contains(stage) ? JoinPath(session.dir, folder_of[stage].get<std::string>()) : std::string();
  };
  json top_view = nullptr;
  const TrajectoryPlot plot = DrawTrajectory(session.dir, folder_of, out, &top_view);
  m["top_view"] = top_view;

  std::string h = PageHead("session " + session.name);
  h += "<p class=\"" + StatusCss(m["status"].get<std::string>()) + "\">status: <b>" +
       Esc(m["status"].get<std::string>()) + "</b>";
  if (!m["first_incomplete_stage"].is_null())
    h += " &mdash; first stage without a manifest: " + Esc(m["first_incomplete_stage"].get<std::string>());
  if (!m["error"].is_null()) h += "<br>last run: " + Esc(ErrorText(m["error"]));
  h += " &middot; source " + Esc(session.source) +
       " &middot; <a href=\"metrics.json\">metrics.json</a> &middot; <a href=\"../../report/index.html\">job</a></p>\n";
  h += "<h2>Summary</h2>\n" + SummaryTable(m);
  h += "<h2>Trajectory accuracy</h2>\n";
  if (m["trajectory"]["odometry"].is_null() && m["trajectory"]["final"].is_null())
    h += "<p class=\"note\">no ground truth (or no trajectory yet): no ATE/RPE</p>\n";
  h += TrajectoryTable(m);
  if (!plot.written.empty()) {
    const auto [hor, ver] = AxesViewedFrom(plot.up.axis);
    const std::string frame = std::isfinite(plot.rmse_m)
                                  ? " (aligned to the ground truth) in the "
                                  : " (no ground truth: in its own frame, the first camera's) in the ";
    h += "<p class=\"note\">Top view: the " + Esc(plot.which) + " trajectory" + frame + std::string(1, "xyz"[hor]) +
         "-" + std::string(1, "xyz"[ver]) + " plane, seen from " + AxisName(plot.up.axis) +
         ", the up axis. Up axis chosen from the data: " + Esc(plot.up.reason) + ".</p>\n";
    h += Figure(plot.written, "top view of the " + plot.which + " trajectory, ground truth black, estimate blue");
    if (std::isfinite(plot.rmse_m))
      h += Figure("ate_error.png", fmt::format("translational error over time, RMSE {:.2f} cm", 100 * plot.rmse_m));
  }
  h += "<h2>Correspondence filters</h2>\n" + FilterTable(m);
  const std::string pictures = JoinPath(dir_of("filter_correspondences"), "pictures");
  const std::vector<std::string> pics = ListDir(pictures, ".png");
  for (size_t k = 0; k < pics.size() && k < static_cast<size_t>(kMaxPictures); ++k) {
    const std::string name = "pair_" + pics[k];
    if (CopyBeside(JoinPath(pictures, pics[k]), out, name))
      h += Figure(name, PairCaption(pics[k]) + " (kept matches green)");
  }
  h += "<h2>Loops</h2>\n" + LoopTable(JoinPath(dir_of("refine_bundle"), "loops.tsv"));
  h += "<h2>Map</h2>\n";
  bool any_preview = false;
  if (CopyBeside(JoinPath(dir_of("fuse_map"), "preview_top.png"), out, "map_top.png"))
    h += Figure("map_top.png",
                "map from above: orthographic along the cameras' mean up direction (mean camera -y) in the map's "
                "frame (the first camera's), camera path red, scale bar bottom left"),
        any_preview = true;
  if (CopyBeside(JoinPath(dir_of("fuse_map"), "preview_camera.png"), out, "map_camera.png"))
    h += Figure("map_camera.png", "map through the first fused camera"), any_preview = true;
  if (!any_preview) h += "<p class=\"note\">no map preview</p>\n";
  h += "<h2>Timings</h2>\n" + TimingTable(m);
  h += "<h2>Sensor estimate (align_pairs)</h2>\n" + SensorEstimateTable(m);
  const std::string sensor = SensorSection(JoinPath(session.dir, "job.resolved.yaml"));
  if (!sensor.empty())
    h += "<p class=\"note\">The job's sensor model (job.resolved.yaml); align_pairs' estimate above replaces the "
         "values it estimated, for align_pairs and refine_bundle.</p>\n" +
         sensor;
  h += "</body></html>\n";
  WriteFileAtomic(JoinPath(out, "metrics.json"), m.dump(1) + "\n");
  WriteFileAtomic(JoinPath(out, "index.html"), h);
  return m;
}

json WriteJobReport(const std::string& job_name, const std::string& workspace,
                    const std::vector<ReportSession>& sessions, const std::vector<std::string>& skipped,
                    const std::vector<ReportStage>& stages) {
  std::vector<json> per;
  for (const ReportSession& s : sessions) per.push_back(WriteSessionReport(s, stages));
  // Failures first, then sessions not complete, otherwise in job order.
  std::vector<size_t> order(per.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return StatusRank(per[a]) < StatusRank(per[b]); });
  json j = {{"job", job_name}, {"sessions", json::array()}, {"skipped_sessions", skipped}};
  for (size_t k : order) j["sessions"].push_back(per[k]);

  std::string h = PageHead("job " + job_name);
  h += fmt::format(
      "<p>{} sessions &middot; <a href=\"metrics.json\">metrics.json</a>. Lengths in cm, times in s; "
      "&ndash; = no data. Click a heading to sort (needs JavaScript).</p>\n",
      sessions.size());
  // What went wrong, above the table (which lists failed sessions first too).
  std::string failures;
  for (const json& s : j["sessions"])
    if (!s["error"].is_null())
      failures += "<li><a href=\"../" + Esc(s["session"].get<std::string>()) + "/report/index.html\">" +
                  Esc(s["session"].get<std::string>()) + "</a>: " + Esc(ErrorText(s["error"])) + "</li>\n";
  if (!failures.empty()) h += "<p>Sessions whose last run failed:</p><ul class=\"failed\">\n" + failures + "</ul>\n";
  h +=
      "<table class=\"sortable\"><thead><tr><th>session</th><th>status</th><th>frames</th><th>failed frames</th>"
      "<th>pairs</th><th>failed pairs</th><th>ATE odometry [cm]</th><th>ATE pose graph [cm]</th><th>ATE final [cm]</th>"
      "<th>RPE final 1 frame [cm]</th><th>loops accepted</th><th>map points</th>";
  // Stage names may break after '_' so the table fits a screen.
  for (const ReportStage& s : stages) {
    std::string name = Esc(s.name);
    for (size_t at = name.find('_'); at != std::string::npos; at = name.find('_', at + 6)) name.insert(at + 1, "<wbr>");
    h += "<th>" + name + " [s]</th>";
  }
  h += "<th>total [s]</th></tr></thead><tbody>\n";
  for (size_t r = 0; r < j["sessions"].size(); ++r) {
    const json& s = j["sessions"][r];
    const std::string b = "/sessions/" + std::to_string(r);
    const std::string name = s["session"];
    const std::string status =
        s["status"].get<std::string>() +
        (s["first_incomplete_stage"].is_null() ? "" : " (" + s["first_incomplete_stage"].get<std::string>() + ")");
    h += "<tr class=\"" + StatusCss(s["status"].get<std::string>()) + "\"><td data-value=\"" + Esc(name) +
         "\"><a href=\"../" + Esc(name) + "/report/index.html\">" + Esc(name) + "</a></td>" + TextCell(status) +
         Cell(j, b + "/frames/extracted") + Cell(j, b + "/frames/failed") + Cell(j, b + "/pairs/total") +
         Cell(j, b + "/pairs/failed_alignment") + Cell(j, b + "/trajectory/odometry/ate_rmse_m", 100, 3) +
         Cell(j, b + "/trajectory/pose_graph/ate_rmse_m", 100, 3) +
         Cell(j, b + "/trajectory/final/ate_rmse_m", 100, 3) +
         Cell(j, b + "/trajectory/final/rpe_frames_trans_rmse_m", 100, 2) + Cell(j, b + "/loops/accepted") +
         Cell(j, b + "/map/points");
    for (size_t k = 0; k < stages.size(); ++k) h += Cell(j, b + "/stages/" + std::to_string(k) + "/total_s", 1, 2);
    h += Cell(j, b + "/total_s", 1, 2) + "</tr>\n";
  }
  h += "</tbody></table>\n";
  if (!skipped.empty()) {
    h += "<p>Skipped (optional, folder missing):</p><ul>\n";
    for (const auto& s : skipped) h += "<li>" + Esc(s) + "</li>\n";
    h += "</ul>\n";
  }
  h += kSortScript;
  h += "</body></html>\n";
  const std::string out = JoinPath(workspace, "report");
  MakeDirs(out);
  WriteFileAtomic(JoinPath(out, "metrics.json"), j.dump(1) + "\n");
  WriteFileAtomic(JoinPath(out, "index.html"), h);
  return j;
}

}  // namespace recon
