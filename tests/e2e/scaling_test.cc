// Cost linear in the session (issue 23): on synthetic walks that keep revisiting the same places,
// 4x the frames must not cost refine_bundle or fuse_map more than 1.5x the CPU time per frame.
// CPU time (user + sys of the stage process) rather than wall time: the machine is shared.
// Bundle adjustment runs in windows of 40 frames here (the stage's default window is longer than
// these sessions), so the 160-frame session exercises the windowed path.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <string>

#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

double ChildrenCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return u.ru_utime.tv_sec + u.ru_utime.tv_usec * 1e-6 + u.ru_stime.tv_sec + u.ru_stime.tv_usec * 1e-6;
}

struct SessionCost {
  double refine_cpu_s = 0, fuse_cpu_s = 0;
  int64_t loop_candidates = 0;
  std::string ba_report;
  double ate_pose_graph_m = 0, ate_final_m = 0;
};

SessionCost RunWalk(int frames) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(
      d,
      "{preset: middle, trajectory: walk, walk_pass_frames: 40, num_frames: " + std::to_string(frames) +
          ", camera: {width: 320, height: 240, fx: 262.5, fy: 262.5, cx: 159.5, cy: 119.5}, noise: {enabled: true}}",
      "  refine_bundle: {bundle_adjustment: {window_frames: 40}}\n");
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  SessionCost c;
  auto stage_cpu = [&](const std::string& bin) {
    const double t0 = ChildrenCpuSeconds();
    EXPECT_EQ(testing::RunCommand(testing::BinPath(bin) + " --job " + job + " --force --quiet", &out), 0) << out;
    return ChildrenCpuSeconds() - t0;
  };
  c.refine_cpu_s = stage_cpu("recon-refine-bundle");
  c.fuse_cpu_s = stage_cpu("recon-fuse-map");
  const std::string refined = d / "ws/s/50_refined";
  c.loop_candidates = ReadManifest(refined).counts["loop_candidates"];
  c.ba_report = testing::ReadText(JoinPath(refined, "ceres_report.txt"));
  c.ate_pose_graph_m = testing::AteRmseFromJson(testing::ReadText(JoinPath(refined, "metrics.json")), "pose_graph");
  c.ate_final_m = testing::AteRmseFromJson(testing::ReadText(JoinPath(refined, "metrics.json")), "final");
  return c;
}

TEST(Scaling, RefineAndFuseCpuPerFrameGrowAtMostOneAndAHalfTimes) {
  const SessionCost a = RunWalk(40), b = RunWalk(160);
  // The long session revisits places (loops found) and is adjusted in windows; the short one is
  // one window.
  EXPECT_GT(b.loop_candidates, a.loop_candidates);
  EXPECT_NE(b.ba_report.find("# window 3:"), std::string::npos);
  EXPECT_EQ(a.ba_report.find("# window"), std::string::npos);
  const double refine_ratio = (b.refine_cpu_s / 160) / (a.refine_cpu_s / 40);
  const double fuse_ratio = (b.fuse_cpu_s / 160) / (a.fuse_cpu_s / 40);
  RecordProperty("refine_ratio", std::to_string(refine_ratio));
  RecordProperty("fuse_ratio", std::to_string(fuse_ratio));
  std::printf("refine_bundle CPU %.2f s (40 frames), %.2f s (160): per-frame ratio %.2f\n", a.refine_cpu_s,
              b.refine_cpu_s, refine_ratio);
  std::printf("fuse_map CPU %.2f s (40 frames), %.2f s (160): per-frame ratio %.2f\n", a.fuse_cpu_s, b.fuse_cpu_s,
              fuse_ratio);
  EXPECT_LE(refine_ratio, 1.5);
  EXPECT_LE(fuse_ratio, 1.5);
  // Windows must not undo what bundle adjustment is for: the final trajectory stays within 10 %
  // (or 2 mm) of the pose graph it starts from.
  EXPECT_LE(b.ate_final_m, std::max(1.1 * b.ate_pose_graph_m, b.ate_pose_graph_m + 0.002));
}

}  // namespace
}  // namespace recon
