// The driver over a real (synthetic) workspace: `recon status` follows each stage's upstream
// under the job, `recon stages` lists the stage table, and a write that fails (no space, a file
// where a folder should be) exits 1 naming the path and leaves no manifest.
#include <gtest/gtest.h>

#include <sstream>

#include "pipeline/io/file_util.h"
#include "pipeline/stage/stage_table.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

constexpr const char* kSynthetic = "{preset: middle, trajectory: trail, num_frames: 6}";

// The state column of `recon status` for each stage of session s.
std::map<std::string, std::string> StatusOf(const std::string& job, const std::string& args = "") {
  std::string out;
  EXPECT_EQ(testing::RunRecon("status " + job + args, &out), 0) << out;
  std::map<std::string, std::string> state;
  std::istringstream in(out);
  for (std::string line; std::getline(in, line);) {
    std::istringstream f(line);
    std::string stage, word;
    f >> stage >> word;
    if (!FindStageId(stage)) continue;
    state[stage] = word == "up" ? "up to date" : word;
  }
  return state;
}

TEST(Driver, StatusFollowsTheUpstreamTheJobNames) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, kSynthetic, "  fuse_map: {poses: odometry, preview: false}\n");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --only fuse_map --quiet", &out), 0) << out;
  std::map<std::string, std::string> st = StatusOf(job);
  EXPECT_EQ(st["align_pairs"], "up to date");
  EXPECT_EQ(st["refine_bundle"], "missing");
  EXPECT_EQ(st["fuse_map"], "up to date") << "fuse_map reads 40_pairwise under poses: odometry, not 50_refined";
  // Fusing the refined poses instead needs refine_bundle first.
  st = StatusOf(job, " --poses refined");
  EXPECT_NE(st["fuse_map"], "up to date");
  // A stage upstream of fuse_map that changes makes it stale, although its own manifest matches.
  st = StatusOf(job, " --set stages.align_pairs.fit.max_iterations=7");
  EXPECT_EQ(st["align_pairs"], "stale");
  EXPECT_EQ(st["fuse_map"], "stale");
  EXPECT_EQ(st["cache_features"], "up to date");
}

TEST(Driver, StagesListsTheStageTable) {
  std::string out;
  ASSERT_EQ(testing::RunRecon("stages", &out), 0) << out;
  for (const StageIdentity& s : StageTable()) {
    EXPECT_NE(out.find(s.name), std::string::npos) << s.name;
    EXPECT_NE(out.find(s.folder), std::string::npos) << s.folder;
    EXPECT_TRUE(FileExists(testing::BinPath(s.binary))) << s.binary;
  }
}

TEST(Driver, AFullDiskExitsOneNamingTheFileAndLeavesNoManifest) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, kSynthetic);
  std::string out;
  // A file-size limit stands in for a full disk: writes past 64 KiB fail (EFBIG), as with ENOSPC.
  const int rc = testing::RunCommand(
      "trap '' XFSZ; ulimit -f 64; " + testing::BinPath("recon") + " run " + job + " --until extract_frames --quiet",
      &out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find(d / "ws/s/"), std::string::npos) << out;
  EXPECT_NE(out.find("File too large"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/10_frames/manifest.yaml"));
}

TEST(Driver, AnUnwritableWorkspaceExitsOneNamingThePath) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(d, kSynthetic);
  testing::WriteText(d / "ws", "a file where the workspace folder should be\n");
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --until extract_frames --quiet", &out), 1) << out;
  EXPECT_NE(out.find(d / "ws/s"), std::string::npos) << out;
  EXPECT_NE(out.find("cannot create folder"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
