// refine_bundle's laser loops (stages.refine_bundle.laser.loops): a synthetic laser session that
// walks along the room and comes back over its own spots, with an odometry made to drift (align_pairs'
// ICP on 0.3 m voxels, one iteration), and a straight trail that never comes back. The refined
// trajectory is the pose graph of the ICP edges (laser.relax: false), so only the loops can undo
// the drift. Checked against the synthetic ground truth: the revisits are found and each loop's
// transform is right, the loops lower the ATE against the same run without them, and the trail gets
// no loop.
#include <gtest/gtest.h>

#include <sstream>

#include "pipeline/config/job.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

void RunJob(const std::string& job_file, const std::vector<std::string>& overrides = {}) {
  const JobSpec job = LoadCheckedJob(job_file, overrides);
  RunOptions ro;
  ro.quiet = true;
  ASSERT_EQ(RunStages(job, ro, StageId::kExtractFrames, StageId::kRefineBundle), 0);
}

// Rows of 50_refined/loops.tsv (header skipped), split at tabs.
std::vector<std::vector<std::string>> LoopRows(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(ReadFileToString(path));
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> row;
    std::istringstream ls(line);
    for (std::string cell; std::getline(ls, cell, '\t');) row.push_back(cell);
    rows.push_back(row);
  }
  return rows;
}

size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

TEST(LaserLoops, RevisitsCloseTheDriftAndATrailGetsNone) {
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(
      job,
      "schema_version: 1\njob: {workspace: ws}\nsessions:\n"
      "  - name: walk\n    source: synthetic_laser\n"
      "    synthetic: {preset: middle, trajectory: walk, num_frames: 16, walk_pass_frames: 8, "
      "step_m: 0.3, step_deg: 2}\n"
      "    synthetic_laser: {sensor: tilting_2d}\n"
      "  - name: trail\n    source: synthetic_laser\n"
      "    synthetic: {preset: middle, trajectory: trail, num_frames: 12, step_m: 0.3, step_deg: 2}\n"
      "    synthetic_laser: {sensor: tilting_2d}\n"
      "stages:\n"
      "  align_pairs: {laser: {voxel_size_m: 0.3, icp: {max_iterations: 1}, radius_schedule_voxels: [1]}}\n"
      "  refine_bundle: {laser: {relax: false, loops: {min_separation_frames: 4}}}\n");
  RunJob(job);
  const std::string walk = d / "ws/walk/50_refined";
  const Manifest m = ReadManifest(walk);
  const int64_t accepted = m.counts.at("loops_accepted");
  // Frames 8 + k and 8 - k stand on the same spot: the second pass revisits 4 spots at least 4 frames back.
  EXPECT_GE(accepted, 3);
  EXPECT_EQ(m.counts.at("loops_active"), accepted);
  int rows_accepted = 0;
  for (const auto& r : LoopRows(walk + "/loops.tsv")) {
    ASSERT_EQ(r.size(), 11u);
    if (r[8] != "accept") continue;
    ++rows_accepted;
    EXPECT_LT(std::stod(r[9]), 0.05) << "loop " << r[0] << " -> " << r[1];  // against the reference, m
    EXPECT_LT(std::stod(r[10]), 1.0) << "loop " << r[0] << " -> " << r[1];  // deg
  }
  EXPECT_EQ(rows_accepted, accepted);
  EXPECT_EQ(int64_t(Count(ReadFileToString(walk + "/graph.g2o"), "# recon:loop")), accepted);
  const double odometry = testing::AteRmseFromJson(testing::ReadText(walk + "/metrics.json"), "odometry");
  const double with_loops = testing::AteRmseFromJson(testing::ReadText(walk + "/metrics.json"), "final");
  // The trail: no revisit, no loop.
  const Manifest t = ReadManifest(d / "ws/trail/50_refined");
  EXPECT_EQ(t.counts.at("loop_candidates"), 0);
  EXPECT_EQ(t.counts.at("loops_accepted"), 0);

  RunJob(job, {"stages.refine_bundle.laser.loops.enabled=false"});
  EXPECT_EQ(ReadManifest(walk).counts.at("loops_accepted"), 0);
  const double without = testing::AteRmseFromJson(testing::ReadText(walk + "/metrics.json"), "final");
  std::printf("walk ATE RMSE: odometry %.2f cm, refined without loops %.2f cm, with %lld loops %.2f cm\n",
              odometry * 100, without * 100, static_cast<long long>(accepted), with_loops * 100);
  // The loops tie the revisited spots only (the drift within each pass stays): a quarter off at least.
  EXPECT_LT(with_loops, 0.75 * without);
}

}  // namespace
}  // namespace recon
