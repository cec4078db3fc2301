// The figures of a session's report (report/metrics.json), gathered from what its stages left on
// disk: the stage manifests (counts, timings), 30_correspondences/stats.csv (per-filter counts),
// 40_pairwise/ and 50_refined/metrics.json (ATE/RPE), 40_pairwise/sensor_estimate.yaml,
// 50_refined/loops.tsv and 60_map/stats.yaml.
// Nothing is recomputed. A figure with no data (stage not run, no ground truth, an RPE with no
// pair) is null, never 0.
//
// Units: lengths in metres (keys end in _m), angles in degrees (_deg), times in seconds (_s).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace recon {

// A stage as the report lists it: its name and its folder under the session folder.
struct ReportStage {
  std::string name;    // e.g. "align_pairs"
  std::string folder;  // e.g. "40_pairwise"
};

// One session's figures:
//   session, status ("complete" | "partial" | "failed" | "not run"), first_incomplete_stage (null
//   when complete), error {exit_code, stage (or null), message} of the last run when it failed
//   (<session>/run_error.txt, io/session_error.h) or null,
//   frames {listed, ok, failed}, pairs {total, failed, rescued_by_icp}, filters {step: matches kept
//   after it, summed over pairs}, quality {true_inliers, kept_true, kept_false, precision},
//   trajectory {odometry|pose_graph|final: {num_associated, ate_rmse_m, ate_mean_m, ate_max_m,
//   ate_rot_rmse_deg, rpe_frames_trans_rmse_m, rpe_frames_rot_rmse_deg, rpe_s_trans_rmse_m,
//   rpe_s_rot_rmse_deg} or null}, loops {candidates, accepted, active}, map {points, voxels,
//   voxel_size_m, frames_fused}, sensor {correspondences, colour_readout_s | depth_readout_s |
//   depth_sigma_coeff_per_m: {value, sigma, unit, estimated, note}} (align_pairs' estimate, null
//   before it ran), stages [{name, folder, complete, total_s, timings_s {...}, counts {...}}], total_s.
// Throws InputError naming the file when a file that is present cannot be parsed.
nlohmann::json SessionMetrics(const std::string& session_dir, const std::string& session_name,
                              const std::vector<ReportStage>& stages);

// The value at a JSON pointer ("/trajectory/final/ate_rmse_m"), or null when any part is missing.
nlohmann::json MetricAt(const nlohmann::json& j, const std::string& pointer);

}  // namespace recon
