// align_pairs' hybrid alignment (stages/align_pairs/align_pairs_options.h HybridAlignOptions) on
// real wide-baseline keyframes: frames 30-33 of the fr3 cabinet keyframes, whose pairs have weak
// feature fits (6 inliers) and a failed one. The dense candidates must be recorded as the pairs'
// method and counted, must lower the odometry error against the reference poses, and give the
// same bytes with 1 and 2 threads.
#include <gtest/gtest.h>

#include "pipeline/io/manifest.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

std::string CabinetJob(const testing::TempDir& d, const std::string& data) {
  const std::string job = d / "job.yaml";
  testing::WriteText(job, "schema_version: 1\njob: {name: t, workspace: " + (d / "ws") +
                              ", threads: 2}\nsessions:\n  - {name: s, source: tum, path: " + data +
                              ", frames: {first: 30, last: 33}}\n");
  return job;
}

TEST(HybridAlignment, WeakAndFailedCabinetPairsAreAlignedDenselyAndTheOdometryImproves) {
  RECON_REQUIRE_DATASET(data, "tum_fr3_cabinet_58keyframes");
  testing::TempDir d;
  const std::string job = CabinetJob(d, data);
  std::string out;
  ASSERT_EQ(testing::RunRecon(
                "run " + job + " --until align_pairs --quiet --set stages.align_pairs.hybrid.enabled=false", &out),
            0)
      << out;
  const double without = testing::AteRmseFromJson(testing::ReadText(d / "ws/s/40_pairwise/metrics.json"));
  ASSERT_EQ(testing::RunRecon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  const double with = testing::AteRmseFromJson(testing::ReadText(d / "ws/s/40_pairwise/metrics.json"));
  const std::string tsv = testing::ReadText(d / "ws/s/40_pairwise/edges.tsv");
  EXPECT_NE(tsv.find("\tdense rgbd from "), std::string::npos) << tsv;
  const Manifest m = ReadManifest(d / "ws/s/40_pairwise");
  EXPECT_GT(m.counts.at("pairs_weak_feature_fit"), 0);
  EXPECT_GT(m.counts.at("pairs_weak_replaced_by_dense") + m.counts.at("pairs_failed_aligned_by_dense"), 0);
  EXPECT_NE(out.find("hybrid: "), std::string::npos) << out;
  EXPECT_LT(with, without) << "hybrid " << with << " m, without " << without << " m";
  // Byte-identical with one thread (OpenCV's odometry runs in the sequential part of the step).
  ASSERT_EQ(testing::RunRecon(
                "run " + job + " --until align_pairs --quiet --threads 1 --set job.workspace=" + (d / "ws1"), &out),
            0)
      << out;
  EXPECT_EQ(testing::ReadText(d / "ws1/s/40_pairwise/trajectory.tum"),
            testing::ReadText(d / "ws/s/40_pairwise/trajectory.tum"));
  EXPECT_EQ(testing::ReadText(d / "ws1/s/40_pairwise/edges.tsv"), tsv);
}

}  // namespace
}  // namespace recon
