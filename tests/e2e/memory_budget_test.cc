// job.memory_budget_mb through the driver (pipeline/core/memory_budget.h): under the default budget
// a job runs and each stage logs its largest estimate against that budget; a budget below a
// stage's estimate fails that stage (exit 1) with the estimate, the budget and the key to raise,
// leaves no manifest for it and keeps every stage before it, and a rerun with the default budget
// then runs only that stage.
#include <gtest/gtest.h>

#include <cmath>
#include <regex>

#include "pipeline/core/memory_budget.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

constexpr const char* kSynthetic = "{preset: middle, trajectory: trail, num_frames: 6}";

// The MB figure of stage's "largest memory estimate" line in a run's output and what it was of.
double LargestEstimateMb(const std::string& out, const std::string& stage, std::string* what) {
  std::smatch m;
  const std::regex re("\\[" + stage +
                      "\\] s: largest memory estimate ([0-9.]+) MB of the budget [0-9.]+ MB: ([^\\n]*)");
  if (!std::regex_search(out, m, re)) return std::nan("");
  *what = m[2];
  return std::stod(m[1]);
}

TEST(MemoryBudget, ATinyBudgetFailsTheFirstStageThatDecodesAnImage) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, kSynthetic);
  std::string out;
  // 640 x 480 x 3 bytes decoded: more than 1 MB with the file beside it.
  EXPECT_EQ(testing::RunRecon("run " + job + " --memory-budget-mb 1 --quiet", &out), 1) << out;
  for (const char* w : {"error: session s: stage extract_frames: memory budget exceeded: decoding",
                        "the budget is 1.0 MB", "job.memory_budget_mb", "--memory-budget-mb N"})
    EXPECT_NE(out.find(w), std::string::npos) << w << "\n" << out;
  EXPECT_FALSE(FileExists(d / "ws/s/10_frames/manifest.yaml"));
  EXPECT_FALSE(FileExists(d / "ws/s/20_features/manifest.yaml")) << "nothing after the failed stage ran";
  // The same through the job key.
  EXPECT_EQ(testing::RunRecon("run " + job + " --set job.memory_budget_mb=1 --quiet", &out), 1) << out;
  EXPECT_NE(out.find("stage extract_frames: memory budget exceeded"), std::string::npos) << out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --set job.memory_budget_mb=-1 --quiet", &out), 2) << out;
  EXPECT_NE(out.find("memory_budget_mb"), std::string::npos) << out;
}

TEST(MemoryBudget, AStageOverTheBudgetFailsAloneAndTheStagesBeforeItStay) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, kSynthetic);
  std::string out;
  // The default budget: a stated share of this machine's memory; the whole job fits.
  ASSERT_EQ(testing::RunRecon("run " + job, &out), 0) << out;
  const std::string default_budget = FormatMegabytes(MemoryBudgetFromMb(0));
  EXPECT_NE(out.find("largest memory estimate"), std::string::npos) << out;
  EXPECT_NE(out.find("of the budget " + default_budget), std::string::npos) << default_budget << "\n" << out;
  std::string what;
  const double ba_mb = LargestEstimateMb(out, "refine_bundle", &what);
  ASSERT_FALSE(std::isnan(ba_mb)) << out;
  EXPECT_EQ(what.rfind("bundle adjustment of 6 frames", 0), 0u) << what;
  const double map_mb = LargestEstimateMb(out, "fuse_map", &what);
  ASSERT_FALSE(std::isnan(map_mb)) << out;
  EXPECT_EQ(what.rfind("the voxel map", 0), 0u) << what;
  const int64_t map_bytes = ReadManifest(d / "ws/s/60_map").counts.at("memory_bytes");
  EXPECT_LE(map_bytes, static_cast<int64_t>((map_mb + 0.05) * (1 << 20))) << "the estimate bounds the map from above";

  // fuse_map under half its map: it fails before the frame that would pass the budget.
  const int half_map_mb = static_cast<int>(map_bytes / 2 >> 20);
  ASSERT_GE(half_map_mb, 2) << "the map is too small for this check: " << map_bytes << " bytes";
  const int rc = testing::RunRecon(
      "run " + job + " --only fuse_map --force --quiet --memory-budget-mb " + std::to_string(half_map_mb), &out);
  EXPECT_EQ(rc, 1) << out;
  // (after its first frame already: the first frame's map is more than half the final one)
  EXPECT_NE(out.find("error: session s: stage fuse_map: memory budget exceeded: the voxel map "), std::string::npos)
      << out;
  EXPECT_NE(out.find("the budget is " + std::to_string(half_map_mb) + ".0 MB"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/60_map/manifest.yaml"));
  for (const char* f : {"10_frames", "20_features", "30_correspondences", "40_pairwise", "50_refined"})
    EXPECT_TRUE(FileExists(d / ("ws/s/" + std::string(f) + "/manifest.yaml"))) << f;

  // refine_bundle under its bundle adjustment's estimate.
  const int small_mb = static_cast<int>(std::floor(ba_mb / 2));
  ASSERT_GE(small_mb, 1) << "bundle adjustment estimate " << ba_mb << " MB";
  EXPECT_EQ(
      testing::RunRecon(
          "run " + job + " --only refine_bundle --force --quiet --memory-budget-mb " + std::to_string(small_mb), &out),
      1)
      << out;
  EXPECT_NE(out.find("stage refine_bundle: memory budget exceeded: bundle adjustment of 6 frames"), std::string::npos)
      << out;
  EXPECT_FALSE(FileExists(d / "ws/s/50_refined/manifest.yaml"));
  EXPECT_TRUE(FileExists(d / "ws/s/40_pairwise/manifest.yaml"));

  // The default budget again: only the two failed stages run.
  ASSERT_EQ(testing::RunRecon("run " + job + " --quiet", &out), 0) << out;
  EXPECT_TRUE(std::regex_search(out, std::regex("align_pairs +s +up to date"))) << out;
  EXPECT_TRUE(std::regex_search(out, std::regex("fuse_map +s +ok"))) << out;
  EXPECT_TRUE(FileExists(d / "ws/s/60_map/manifest.yaml"));
  EXPECT_EQ(ReadManifest(d / "ws/s/60_map").counts.at("memory_bytes"), map_bytes) << "the same map";
}

// stages.<stage>.memory_budget_mb: one stage's own budget in place of the job's, validated with the
// job before anything runs, and not part of the stage's config (changing it reruns nothing).
TEST(MemoryBudget, AStageBudgetAppliesToThatStageOnly) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, kSynthetic);
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --set stages.fuse_map.memory_budget_mb=-1 --quiet", &out), 2) << out;
  EXPECT_NE(out.find("stages.fuse_map.memory_budget_mb"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/10_frames/manifest.yaml")) << "refused before any stage ran";

  // 1 MB for fuse_map alone: every stage before it runs under the default budget, fuse_map fails
  // naming its own key (not the job's).
  EXPECT_EQ(testing::RunRecon("run " + job + " --set stages.fuse_map.memory_budget_mb=1 --quiet", &out), 1) << out;
  // (The first estimate over 1 MB is its first colour frame's decoding, on a prefetch thread.)
  EXPECT_NE(out.find("error: session s: stage fuse_map: memory budget exceeded: "), std::string::npos) << out;
  for (const char* w : {"the budget is 1.0 MB", "--set stages.fuse_map.memory_budget_mb=N"})
    EXPECT_NE(out.find(w), std::string::npos) << w << "\n" << out;
  EXPECT_EQ(out.find("job.memory_budget_mb"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/60_map/manifest.yaml"));
  for (const char* f : {"10_frames", "20_features", "30_correspondences", "40_pairwise", "50_refined"})
    EXPECT_TRUE(FileExists(d / ("ws/s/" + std::string(f) + "/manifest.yaml"))) << f;

  // Enough for fuse_map: only it runs, under its own budget; another value reruns nothing.
  ASSERT_EQ(testing::RunRecon("run " + job + " --set stages.fuse_map.memory_budget_mb=4096", &out), 0) << out;
  EXPECT_TRUE(std::regex_search(out, std::regex("refine_bundle +s +up to date"))) << out;
  EXPECT_TRUE(std::regex_search(out, std::regex("\\[fuse_map\\] s: largest memory estimate [0-9.]+ MB of the budget "
                                                "4096.0 MB")))
      << out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --set stages.fuse_map.memory_budget_mb=2048 --quiet", &out), 0) << out;
  EXPECT_TRUE(std::regex_search(out, std::regex("fuse_map +s +up to date"))) << out;

  // A stage budget above a tiny job budget: extract_frames decodes its images under its own 64 MB,
  // and the next stage that decodes one fails under the job's 1 MB.
  EXPECT_EQ(
      testing::RunRecon(
          "run " + job + " --force --quiet --memory-budget-mb 1 --set stages.extract_frames.memory_budget_mb=64", &out),
      1)
      << out;
  EXPECT_TRUE(FileExists(d / "ws/s/10_frames/manifest.yaml")) << out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex("stage ([a-z_]+): memory budget exceeded"))) << out;
  EXPECT_NE(m[1], "extract_frames") << out;
  EXPECT_NE(out.find("the budget is 1.0 MB (job.memory_budget_mb"), std::string::npos) << out;
}

// A laser session's fuse_map: the scans' returns and their voxels are checked before each scan
// joins (the 3DTK corridor: three scans of about 63000 returns each).
TEST(MemoryBudget, TheLaserVoxelMapIsChecked) {
  RECON_REQUIRE_DATASET(dir, "3dtk_slam6d_example_scans");
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws, threads: 2}\nsessions:\n  - {name: c, source: uos, "
                     "path: " +
                         dir + "}\n");
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --set stages.fuse_map.memory_budget_mb=1 --quiet", &out), 1) << out;
  EXPECT_NE(out.find("error: session c: stage fuse_map: memory budget exceeded: the laser returns with the next scan"),
            std::string::npos)
      << out;
  EXPECT_FALSE(FileExists(d / "ws/c/60_map/manifest.yaml"));
  EXPECT_TRUE(FileExists(d / "ws/c/50_refined/manifest.yaml"));
}

}  // namespace
}  // namespace recon
