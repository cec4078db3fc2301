// The stage table: run order, unique names/folders/executables, lookups, and folders from the table.
#include <gtest/gtest.h>

#include <set>

#include "pipeline/stage/stage.h"

namespace recon {
namespace {

TEST(StageTable, OrderAndUniqueIdentity) {
  const auto& t = StageTable();
  ASSERT_EQ(t.size(), 7u);
  std::set<std::string> names, folders, binaries;
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(StageIndex(t[i].id), i);
    EXPECT_EQ(&Identity(t[i].id), &t[i]);
    EXPECT_EQ(FindStageId(t[i].name), t[i].id);
    EXPECT_TRUE(names.insert(t[i].name).second);
    EXPECT_TRUE(folders.insert(t[i].folder).second);
    EXPECT_TRUE(binaries.insert(t[i].binary).second);
    if (i > 0) EXPECT_LT(t[i - 1].folder, t[i].folder) << "folders sort in run order";
  }
  EXPECT_EQ(t.front().name, "calibrate_extrinsics");
  EXPECT_EQ(Identity(StageId::kExtractFrames).folder, "10_frames");
  EXPECT_EQ(Identity(StageId::kFuseMap).folder, "60_map");
  EXPECT_FALSE(FindStageId("fuse_maps").has_value());
}

TEST(StageTable, ContextFindsUpstreamFoldersThroughTheTable) {
  StageContext ctx;
  ctx.session_dir = "/ws/s";
  EXPECT_EQ(ctx.DirOf(StageId::kAlignPairs), "/ws/s/40_pairwise");
}

}  // namespace
}  // namespace recon
