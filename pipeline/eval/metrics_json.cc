#include "pipeline/eval/metrics_json.h"

#include <yaml-cpp/yaml.h>

#include <optional>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/session_error.h"

namespace recon {
namespace {

using nlohmann::json;

std::optional<Manifest> ManifestOf(const std::string& dir) {
  if (!FileExists(JoinPath(dir, kManifestName))) return std::nullopt;
  return ReadManifest(dir);
}

json Count(const std::optional<Manifest>& m, const std::string& key) {
  if (!m) return nullptr;
  const auto it = m->counts.find(key);
  return it == m->counts.end() ? json(nullptr) : json(it->second);
}

json ReadJsonFile(const std::string& path) {
  try {
    return json::parse(ReadFileToString(path));
  } catch (const json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
}

// The RMSE of a statistics object, null when it has no sample.
json Rmse(const json& stats, const char* field = "rmse") {
  if (!stats.is_object() || stats.value("count", 0) <= 0) return nullptr;
  return stats.at(field);
}

// The report's summary of one trajectory_metrics.h evaluation object.
json TrajectorySummary(const json& e) {
  const json& ate = e.at("ate");
  json rpe_f = nullptr, rpe_fr = nullptr, rpe_s = nullptr, rpe_sr = nullptr;
  if (e.at("rpe_frames").value("num_pairs", 0) > 0) {
    rpe_f = Rmse(e["rpe_frames"]["trans_m"]);
    rpe_fr = Rmse(e["rpe_frames"]["rot_deg"]);
  }
  if (e.at("rpe_seconds").value("num_pairs", 0) > 0) {
    rpe_s = Rmse(e["rpe_seconds"]["trans_m"]);
    rpe_sr = Rmse(e["rpe_seconds"]["rot_deg"]);
  }
  return {{"num_associated", e.at("num_associated")},
          {"alignment", ate.at("alignment")},
          {"ate_rmse_m", Rmse(ate.at("trans_m"))},
          {"ate_mean_m", Rmse(ate.at("trans_m"), "mean")},
          {"ate_max_m", Rmse(ate.at("trans_m"), "max")},
          {"ate_rot_rmse_deg", Rmse(ate.at("rot_deg"))},
          {"rpe_frames_trans_rmse_m", rpe_f},
          {"rpe_frames_rot_rmse_deg", rpe_fr},
          {"rpe_s_trans_rmse_m", rpe_s},
          {"rpe_s_rot_rmse_deg", rpe_sr}};
}

// odometry / pose_graph / final from refine_bundle's metrics.json, else the odometry of align_pairs'.
json TrajectoryMetrics(const std::string& pairwise_dir, const std::string& refined_dir, bool pairwise_complete,
                       bool refined_complete) {
  json out = {{"odometry", nullptr}, {"pose_graph", nullptr}, {"final", nullptr}};
  const std::string refined = JoinPath(refined_dir, "metrics.json");
  const std::string pairwise = JoinPath(pairwise_dir, "metrics.json");
  if (refined_complete && FileExists(refined)) {
    const json j = ReadJsonFile(refined);
    try {
      for (const char* k : {"odometry", "pose_graph", "final"})
        if (j.contains(k)) out[k] = TrajectorySummary(j.at(k));
    } catch (const json::exception& e) {
      throw InputError(refined, std::string("unexpected content: ") + e.what());
    }
  } else if (pairwise_complete && FileExists(pairwise)) {
    try {
      out["odometry"] = TrajectorySummary(ReadJsonFile(pairwise));
    } catch (const json::exception& e) {
      throw InputError(pairwise, std::string("unexpected content: ") + e.what());
    }
  }
  return out;
}

// Matches left after each step of the chain, summed over the pairs of stats.csv: the columns from
// "matches" to "kept" in file order.
json FilterCounts(const std::string& path) {
  json steps = json::array();
  if (!FileExists(path)) return steps;
  std::istringstream in(ReadFileToString(path));
  std::string line;
  if (!std::getline(in, line)) return steps;
  std::vector<std::string> head;
  for (std::stringstream ss(line); std::getline(ss, line, ',');) head.push_back(line);
  size_t first = head.size(), last = head.size();
  for (size_t k = 0; k < head.size(); ++k) {
    if (head[k] == "matches") first = k;
    if (head[k] == "kept") last = k;
  }
  if (first >= head.size() || last >= head.size() || last < first) throw InputError(path, "no matches..kept columns");
  std::vector<long long> sums(last - first + 1, 0);
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    std::vector<std::string> cells;
    for (std::stringstream ss(line); std::getline(ss, line, ',');) cells.push_back(line);
    if (cells.size() < last + 1) throw InputError(path, "row " + std::to_string(row) + " is short");
    for (size_t k = first; k <= last; ++k) sums[k - first] += std::atoll(cells[k].c_str());
  }
  for (size_t k = first; k <= last; ++k) steps.push_back({{"step", head[k]}, {"matches", sums[k - first]}});
  return steps;
}

json MapFigures(const std::string& stats_path) {
  json out = {{"points", nullptr}, {"voxels", nullptr}, {"voxel_size_m", nullptr}, {"frames_fused", nullptr}};
  if (!FileExists(stats_path)) return out;
  try {
    const YAML::Node y = YAML::LoadFile(stats_path);
    for (const char* k : {"points", "voxels", "frames_fused"})
      if (y[k]) out[k] = y[k].as<long long>();
    if (y["voxel_size_m"]) out["voxel_size_m"] = y["voxel_size_m"].as<double>();
  } catch (const YAML::Exception& e) {
    throw InputError(stats_path, std::string("not valid YAML: ") + e.what());
  }
  return out;
}

// align_pairs' sensor estimate (40_pairwise/sensor_estimate.yaml): per parameter its value, sigma,
// unit, whether it was estimated and the note (why not); null before align_pairs ran.
json SensorFigures(const std::string& path) {
  if (!FileExists(path)) return nullptr;
  json out = json::object();
  try {
    const YAML::Node y = YAML::LoadFile(path);
    out["correspondences"] = y["correspondences"] ? json(y["correspondences"].as<long long>()) : json(nullptr);
    for (const char* k : {"colour_readout_s", "depth_readout_s", "depth_sigma_coeff_per_m"}) {
      const YAML::Node p = y[k];
      if (!p || !p.IsMap()) throw InputError(path, std::string("no ") + k);
      out[k] = {{"value", p["value"].as<double>()},
                {"sigma", p["sigma"] ? json(p["sigma"].as<double>()) : json(nullptr)},
                {"unit", p["unit"] ? p["unit"].as<std::string>() : ""},
                {"estimated", p["estimated"] && p["estimated"].as<bool>()},
                {"note", p["note"] ? p["note"].as<std::string>() : ""}};
    }
  } catch (const YAML::Exception& e) {
    throw InputError(path, std::string("not valid YAML: ") + e.what());
  }
  return out;
}

}  // namespace

json MetricAt(const json& j, const std::string& pointer) {
  try {
    const json::json_pointer p(pointer);
    return j.contains(p) ? j.at(p) : json(nullptr);
  } catch (const json::exception&) {
    return nullptr;
  }
}

json SessionMetrics(const std::string& session_dir, const std::string& session_name,
                    const std::vector<ReportStage>& stages) {
  std::map<std::string, std::optional<Manifest>> m;
  std::map<std::string, std::string> dir;
  json stage_list = json::array();
  json first_incomplete = nullptr;
  bool any = false, failed = false;
  double total_s = 0;
  for (const ReportStage& s : stages) {
    dir[s.name] = JoinPath(session_dir, s.folder);
    m[s.name] = ManifestOf(dir[s.name]);
    const std::optional<Manifest>& man = m[s.name];
    json st = {{"name", s.name},     {"folder", s.folder},          {"complete", man.has_value()},
               {"total_s", nullptr}, {"timings_s", json::object()}, {"counts", json::object()}};
    if (man) {
      any = true;
      for (const auto& [k, v] : man->timings_s) st["timings_s"][k] = v;
      for (const auto& [k, v] : man->counts) st["counts"][k] = v;
      if (man->timings_s.count("total")) {
        st["total_s"] = man->timings_s.at("total");
        total_s += man->timings_s.at("total");
      }
    } else if (first_incomplete.is_null()) {
      first_incomplete = s.name;
      failed = DirExists(dir[s.name]);  // started, no manifest: it failed or was interrupted
    }
    stage_list.push_back(st);
  }
  auto man = [&](const char* stage) -> const std::optional<Manifest>& {
    static const std::optional<Manifest> none;
    const auto it = m.find(stage);
    return it == m.end() ? none : it->second;
  };
  auto stage_dir = [&](const char* stage) { return dir.count(stage) ? dir.at(stage) : std::string(); };
  json j;
  j["session"] = session_name;
  // The runner's record of a failed last run (io/session_error.h): failed even when the session
  // stopped before any stage folder existed.
  const std::optional<SessionError> error = ReadSessionError(session_dir);
  j["status"] = error || failed ? "failed" : first_incomplete.is_null() ? "complete" : any ? "partial" : "not run";
  j["first_incomplete_stage"] = first_incomplete;
  j["error"] = error ? json{{"exit_code", error->exit_code},
                            {"stage", error->stage.empty() ? json(nullptr) : json(error->stage)},
                            {"message", error->message}}
                     : json(nullptr);
  j["frames"] = {{"listed", Count(man("extract_frames"), "frames_listed")},
                 {"extracted", Count(man("extract_frames"), "frames")},
                 {"failed", Count(man("extract_frames"), "failed_items")},
                 {"with_reference_pose", Count(man("extract_frames"), "frames_with_reference_pose")}};
  j["pairs"] = {{"total", Count(man("filter_correspondences"), "pairs")},
                {"failed_matching", Count(man("filter_correspondences"), "pairs_failed")},
                {"failed_alignment", Count(man("align_pairs"), "pairs_failed")},
                {"rescued_by_icp", Count(man("align_pairs"), "pairs_rescued_by_icp")}};
  j["filters"] = man("filter_correspondences")
                     ? FilterCounts(JoinPath(stage_dir("filter_correspondences"), "stats.csv"))
                     : json::array();
  const json kept_true = Count(man("filter_correspondences"), "quality_kept_true");
  const json kept_false = Count(man("filter_correspondences"), "quality_kept_false");
  json precision = nullptr;
  if (kept_true.is_number() && kept_false.is_number() && kept_true.get<long long>() + kept_false.get<long long>() > 0)
    precision = double(kept_true.get<long long>()) / double(kept_true.get<long long>() + kept_false.get<long long>());
  j["quality"] = {{"true_inliers", Count(man("filter_correspondences"), "quality_true_inliers")},
                  {"kept_true", kept_true},
                  {"kept_false", kept_false},
                  {"precision", precision}};
  j["trajectory"] = TrajectoryMetrics(stage_dir("align_pairs"), stage_dir("refine_bundle"),
                                      man("align_pairs").has_value(), man("refine_bundle").has_value());
  j["loops"] = {{"candidates", Count(man("refine_bundle"), "loop_candidates")},
                {"accepted", Count(man("refine_bundle"), "loops_accepted")},
                {"active", Count(man("refine_bundle"), "loops_active")}};
  j["map"] = man("fuse_map") ? MapFigures(JoinPath(stage_dir("fuse_map"), "stats.yaml")) : MapFigures(std::string());
  j["sensor"] = man("align_pairs") ? SensorFigures(JoinPath(stage_dir("align_pairs"), "sensor_estimate.yaml")) : json();
  j["stages"] = stage_list;
  j["total_s"] = any ? json(total_s) : json(nullptr);
  return j;
}

}  // namespace recon
