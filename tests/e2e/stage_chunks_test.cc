// Item ranges (chunks) of the per-frame stage cache_features and the per-pair stage
// filter_correspondences: a session computed in 1, 2 or 7 parts (--items FIRST:LAST, in any order)
// and merged (--merge) is byte-identical to a whole run (benchmarks/refactor/compare_workspaces.sh
// masks the timing fields); the merge refuses a missing part, an overlapping one and one made with
// other options, naming the part.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "pipeline/stage/stage_table.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {
namespace fs = std::filesystem;

constexpr int kFrames = 8;

// 8 frames, window pairs (7 + 6 = 13 pairs), a picture every 4th pair.
std::string Job(const testing::TempDir& d) {
  return testing::WriteSyntheticJob(d, "{preset: middle, trajectory: trail, num_frames: 8}",
                                    "  filter_correspondences: {pairs: {mode: window, window: 2}, picture_every: 4}\n");
}

std::string Range(int first, int last) { return std::to_string(first) + ":" + std::to_string(last); }

// k near-equal ranges over n items, last one first (order must not matter).
std::vector<std::string> Split(int n, int k) {
  std::vector<std::string> out;
  for (int c = k - 1; c >= 0; --c) out.push_back(Range(c * n / k, (c + 1) * n / k - 1));
  return out;
}

// Runs one chunk of a stage (or the merge, range ""): through the executables when cli (odd
// chunks the stage's own, even ones `recon run --only`), else in this process (fast); returns the
// exit code, *out the output or the error message.
int RunChunk(const std::string& job, const std::string& stage, const std::string& binary, const std::string& range,
             int chunk, std::string* out, bool cli, const std::vector<std::string>& sets = {}) {
  const std::string what = range.empty() ? " --merge" : " --items " + range;
  if (cli) {
    std::string extra;
    for (const std::string& s : sets) extra += " --set " + s;
    if (chunk % 2)
      return testing::RunCommand(testing::BinPath(binary) + " --job " + job + " --quiet" + what + extra, out);
    return testing::RunRecon("run " + job + " --quiet --only " + stage + what + extra, out);
  }
  RunOptions o;
  o.quiet = true;
  o.merge = range.empty();
  if (!o.merge) o.items = ParseItemRange(range, "--items");
  const StageId id = *FindStageId(stage);
  try {
    return RunStages(LoadCheckedJob(job, sets), o, id, id);
  } catch (const ReconError& e) {
    *out = e.what();
    return e.exit_code();
  }
}

int Merge(const std::string& job, const std::string& stage, std::string* out, bool cli) {
  return RunChunk(job, stage, "", "", 0, out, cli);
}

void ExtractFrames(const std::string& job) {
  RunOptions o;
  o.quiet = true;
  ASSERT_EQ(RunStages(LoadCheckedJob(job, {}), o, StageId::kExtractFrames, StageId::kExtractFrames), kExitOk);
}

TEST(StageChunks, MergedPartsAreByteIdenticalToAWholeRunFor1_2And7Chunks) {
  testing::TempDir d;
  const std::string job = Job(d);
  std::string out;
  RunOptions whole;
  whole.quiet = true;
  ASSERT_EQ(RunStages(LoadCheckedJob(job, {}), whole, StageId::kExtractFrames, StageId::kFilterCorrespondences),
            kExitOk);
  const int pairs = static_cast<int>(ReadManifest(d / "ws/s/30_correspondences").counts.at("pairs"));
  ASSERT_EQ(pairs, 13);
  fs::rename(d / "ws", d / "ws_whole");
  for (int k : {1, 2, 7}) {
    SCOPED_TRACE("chunks: " + std::to_string(k));
    fs::remove_all(d / "ws");
    ExtractFrames(job);
    const bool cli = k == 2;  // the command lines once, the rest in this process
    struct Chunked {
      const char *stage, *binary, *folder;
      int items;
    };
    for (const Chunked& c :
         {Chunked{"cache_features", "recon-cache-features", "20_features", kFrames},
          Chunked{"filter_correspondences", "recon-filter-correspondences", "30_correspondences", pairs}}) {
      const std::vector<std::string> ranges = Split(c.items, k);
      for (size_t i = 0; i < ranges.size(); ++i)
        ASSERT_EQ(RunChunk(job, c.stage, c.binary, ranges[i], static_cast<int>(i), &out, cli), 0) << out;
      const std::string dir = d / ("ws/s/" + std::string(c.folder));
      EXPECT_FALSE(FileExists(dir + "/manifest.yaml")) << "parts alone do not make the folder complete";
      EXPECT_EQ(static_cast<int>(std::distance(fs::directory_iterator(dir + "/parts"), fs::directory_iterator())), k);
      ASSERT_EQ(Merge(job, c.stage, &out, cli), 0) << out;
      EXPECT_FALSE(fs::exists(dir + "/parts")) << "the merge removes the parts";
    }
    const std::string cmp = std::string(RECON_SOURCE_DIR) + "/benchmarks/refactor/compare_workspaces.sh " +
                            (d / "ws_whole/s") + " " + (d / "ws/s");
    EXPECT_EQ(testing::RunCommand(cmp, &out), 0) << out;
    // Downstream sees complete, up-to-date folders.
    const JobSpec spec = LoadCheckedJob(job, {});
    for (const StageState& st : SessionStatus(spec, spec.sessions[0], whole)) {
      if (StageIndex(st.stage) > StageIndex(StageId::kFilterCorrespondences)) continue;
      EXPECT_EQ(st.freshness.state, Freshness::kUpToDate) << Identity(st.stage).name << ": " << st.freshness.reason;
    }
  }
}

class StageChunkRefusals : public ::testing::Test {
 protected:
  void SetUp() override {
    job_ = Job(d_);
    ExtractFrames(job_);
  }
  testing::TempDir d_;
  std::string job_;
};

TEST_F(StageChunkRefusals, AMissingPartIsNamed) {
  std::string out;
  ASSERT_EQ(RunChunk(job_, "cache_features", "recon-cache-features", "0:2", 0, &out, false), 0) << out;
  ASSERT_EQ(RunChunk(job_, "cache_features", "recon-cache-features", "6:7", 1, &out, false), 0) << out;
  EXPECT_EQ(Merge(job_, "cache_features", &out, true), 3) << out;
  EXPECT_NE(out.find("20_features/parts/3-5.yaml"), std::string::npos) << out;
  EXPECT_NE(out.find("--items 3:5"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d_ / "ws/s/20_features/manifest.yaml"));
  // A missing tail is named too.
  ASSERT_EQ(RunChunk(job_, "cache_features", "recon-cache-features", "3:5", 0, &out, false), 0) << out;
  fs::remove(d_ / "ws/s/20_features/parts/6-7.yaml");
  EXPECT_EQ(Merge(job_, "cache_features", &out, false), 3) << out;
  EXPECT_NE(out.find("20_features/parts/6-7.yaml"), std::string::npos) << out;
}

TEST_F(StageChunkRefusals, AnOverlappingPartIsNamed) {
  std::string out;
  ASSERT_EQ(RunChunk(job_, "cache_features", "recon-cache-features", "0:4", 0, &out, false), 0) << out;
  ASSERT_EQ(RunChunk(job_, "cache_features", "recon-cache-features", "3:7", 1, &out, false), 0) << out;
  EXPECT_EQ(Merge(job_, "cache_features", &out, false), 3) << out;
  EXPECT_NE(out.find("20_features/parts/3-7.yaml"), std::string::npos) << out;
  EXPECT_NE(out.find("overlaps"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d_ / "ws/s/20_features/manifest.yaml"));
}

TEST_F(StageChunkRefusals, APartMadeWithOtherOptionsIsNamed) {
  std::string out;
  ASSERT_EQ(RunChunk(job_, "cache_features", "recon-cache-features", "0:3", 0, &out, false,
                     {"stages.cache_features.max_failed_fraction=0.5"}),
            0)
      << out;
  ASSERT_EQ(RunChunk(job_, "cache_features", "recon-cache-features", "4:7", 1, &out, false), 0) << out;
  EXPECT_EQ(Merge(job_, "cache_features", &out, false), 3) << out;
  EXPECT_NE(out.find("20_features/parts/0-3.yaml"), std::string::npos) << out;
  EXPECT_NE(out.find("other options"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d_ / "ws/s/20_features/manifest.yaml"));
}

TEST_F(StageChunkRefusals, ItemsNeedOneStageThatSupportsThem) {
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job_ + " --items 0:1", &out), 2) << out;
  EXPECT_NE(out.find("--only"), std::string::npos) << out;
  EXPECT_EQ(testing::RunRecon("run " + job_ + " --only refine_bundle --items 0:1", &out), 2) << out;
  EXPECT_NE(out.find("does not run item ranges"), std::string::npos) << out;
  EXPECT_EQ(testing::RunRecon("run " + job_ + " --only cache_features --items 3:1", &out), 2) << out;
  EXPECT_NE(out.find("not an item range"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
