// extract_frames end to end: a synthetic session and the shared TUM fr1/desk frames; up-to-date
// skip, rerun on a changed option, per-frame failures, determinism across thread counts, and the
// CLI contract (exit codes, resolved job).
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/core/error.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/tum_trajectory.h"
#include "stages/extract_frames/extract_frames.h"
#include "pipeline/driver/job_runner.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {
namespace fs = std::filesystem;

struct StageRun {
  JobSpec job;
  StageReport report;
};

StageRun RunExtract(const std::string& job_file, const std::vector<std::string>& sets = {}, int threads = 2,
                    bool force = false) {
  StageRun r;
  r.job = LoadCheckedJob(job_file, sets);
  StageContext ctx;
  ctx.job = &r.job;
  ctx.session = &r.job.sessions[0];
  ctx.session_dir = r.job.SessionDir(*ctx.session);
  ctx.stage_dir = JoinPath(ctx.session_dir, "10_frames");
  ctx.threads = threads;
  ctx.force = force;
  ctx.quiet = true;
  WriteResolvedJob(r.job, *ctx.session);
  r.report = RunStage(ExtractFramesStage(), ctx);
  return r;
}

std::string SyntheticJob(const testing::TempDir& d, int frames = 6) {
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: syn\n    source: synthetic\n"
                     "    synthetic: {preset: near, trajectory: trail, num_frames: " +
                         std::to_string(frames) + ", noise: {enabled: true}}\n");
  return job;
}

TEST(ExtractFrames, SyntheticSessionEndToEnd) {
  testing::TempDir d;
  const std::string job = SyntheticJob(d);
  const StageRun r = RunExtract(job);
  ASSERT_EQ(r.report.status, StageStatus::kOk) << r.report.summary;
  const std::string dir = d / "ws/syn/10_frames";
  const FrameIndex idx = ReadFrameIndex(dir + "/frames.idx");
  ASSERT_EQ(idx.frames.size(), 6u);
  EXPECT_DOUBLE_EQ(idx.intrinsics.fx, 525.0);
  EXPECT_FALSE(idx.intrinsics.HasDistortion());
  for (const auto& f : idx.frames) {
    EXPECT_TRUE(f.ok());
    EXPECT_TRUE(f.has_pose);
    EXPECT_NEAR(f.median_depth_m, 0.8, 0.25);  // the "near" preset
    const Frame fr = LoadExtractedFrame(dir, idx, f);
    EXPECT_EQ(fr.depth_m.type(), CV_32FC1);
    EXPECT_EQ(fr.color.size(), cv::Size(640, 480));
  }
  const auto ref = ReadTumTrajectory(dir + "/reference.tum");
  ASSERT_EQ(ref.size(), 6u);
  EXPECT_TRUE(ref[3].world_from_cam.ToMatrix().isApprox(idx.frames[3].world_from_cam.ToMatrix(), 1e-9));
  const Manifest m = ReadManifest(dir);
  EXPECT_EQ(m.counts.at("frames"), 6);
  EXPECT_TRUE(FileExists(d / "ws/syn/job.resolved.yaml"));
  EXPECT_NE(testing::ReadText(d / "ws/syn/job.resolved.yaml").find("max_depth_m: 8.0"), std::string::npos);
}

TEST(ExtractFrames, ByteIdenticalWithOneAndTwoThreads) {
  testing::TempDir d;
  const std::string job = SyntheticJob(d, 4);
  RunExtract(job, {"job.workspace=ws1"}, 1);
  RunExtract(job, {"job.workspace=ws2"}, 2);
  for (const std::string f : {"frames.idx", "color/000002.png", "depth/000003.exr", "reference.tum", "frames.tsv"})
    EXPECT_EQ(Sha256File(d / ("ws1/syn/10_frames/" + f)), Sha256File(d / ("ws2/syn/10_frames/" + f))) << f;
  // Every recorded output digest agrees (the manifests differ only in the session path).
  EXPECT_EQ(ReadManifest(d / "ws1/syn/10_frames").outputs, ReadManifest(d / "ws2/syn/10_frames").outputs);
}

TEST(ExtractFrames, TumDeskUpToDateRerunAndUndistortion) {
  RECON_REQUIRE_DATASET(data, "tum_fr1_desk_9frames");
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(
      job, "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: desk, source: tum, path: " + data + "}\n");
  const StageRun first = RunExtract(job);
  ASSERT_EQ(first.report.status, StageStatus::kOk) << first.report.summary;
  const FrameIndex idx = ReadFrameIndex(d / "ws/desk/10_frames/frames.idx");
  ASSERT_EQ(idx.frames.size(), 9u);
  EXPECT_DOUBLE_EQ(idx.intrinsics.fx, 517.3);    // freiburg1, from the folder name
  EXPECT_FALSE(idx.intrinsics.HasDistortion());  // undistorted
  EXPECT_EQ(first.report.manifest.counts.at("undistorted"), 1);
  EXPECT_EQ(ReadTumTrajectory(d / "ws/desk/10_frames/reference.tum").size(), 9u);
  // Undistortion moved pixels: the corners now have no source pixel (depth 0) or changed colour.
  const Frame f0 = LoadExtractedFrame(d / "ws/desk/10_frames", idx, idx.frames[0]);
  EXPECT_EQ(f0.depth_m.at<float>(0, 0), 0.0f);

  // Up to date means nothing is rewritten (files, not a wall-time ratio, which a loaded machine breaks).
  const std::string frames = d / "ws/desk/10_frames";
  std::vector<std::pair<fs::path, fs::file_time_type>> written;
  for (const auto& e : fs::recursive_directory_iterator(frames))
    if (e.is_regular_file()) written.emplace_back(e.path(), fs::last_write_time(e.path()));
  ASSERT_GT(written.size(), 9u);
  const StageRun second = RunExtract(job);
  EXPECT_EQ(second.report.status, StageStatus::kUpToDate);
  size_t files = 0;
  for (const auto& e : fs::recursive_directory_iterator(frames)) files += e.is_regular_file();
  EXPECT_EQ(files, written.size());
  for (const auto& [path, time] : written) EXPECT_EQ(fs::last_write_time(path), time) << path << " rewritten";

  const StageRun third = RunExtract(job, {"stages.extract_frames.max_depth_m=2.0"});
  EXPECT_EQ(third.report.status, StageStatus::kOk);  // a changed option reruns
  const StageRun forced = RunExtract(job, {"stages.extract_frames.max_depth_m=2.0"}, 2, true);
  EXPECT_EQ(forced.report.status, StageStatus::kOk);
}

TEST(ExtractFrames, MissingAndCorruptFramesAreRecordedNotFatal) {
  testing::TempDir d;
  // A TUM folder of 10 frames made from a synthetic render; then break two of them.
  const std::string job = SyntheticJob(d, 10);
  RunExtract(job);
  const std::string src = d / "ws/syn/00_source";
  fs::copy(src, d / "broken", fs::copy_options::recursive);
  std::vector<std::string> depth;
  for (const auto& e : fs::directory_iterator(d / "broken/depth")) depth.push_back(e.path().string());
  std::sort(depth.begin(), depth.end());
  fs::remove(depth[2]);
  testing::WriteText(depth[5], "not a png");
  const std::string job2 = d / "job2.yaml";
  testing::WriteText(job2,
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: b, source: tum, path: broken}\n"
                     "stages:\n  extract_frames: {max_failed_fraction: 0.25}\n");
  const StageRun r = RunExtract(job2);
  EXPECT_EQ(r.report.status, StageStatus::kOk);
  ASSERT_EQ(r.report.failures.size(), 2u);
  EXPECT_EQ(r.report.failures[0].item, 2);
  EXPECT_EQ(r.report.failures[0].reason, "missing_depth");
  EXPECT_EQ(r.report.failures[1].reason, "corrupt_depth");
  EXPECT_NE(r.report.failures[1].detail.find(depth[5]), std::string::npos);
  // Over the threshold: the stage fails and leaves no manifest (the folder is not complete).
  const StageRun f = RunExtract(job2, {"stages.extract_frames.max_failed_fraction=0.1"});
  EXPECT_EQ(f.report.status, StageStatus::kFailed);
  EXPECT_FALSE(FileExists(d / "ws/b/10_frames/manifest.yaml"));
}

TEST(ExtractFrames, CommandLineContract) {
  testing::TempDir d;
  const std::string job = SyntheticJob(d, 3);
  std::string out;
  EXPECT_EQ(testing::RunCommand(testing::BinPath("recon-extract-frames") + " --job " + job + " --quiet", &out), 0)
      << out;
  EXPECT_EQ(testing::RunCommand(testing::BinPath("recon") + " run " + job + " --only extract_frames --quiet", &out), 0)
      << out;
  EXPECT_NE(out.find("up to date"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(testing::BinPath("recon") + " status " + job, &out), 0) << out;
  EXPECT_NE(out.find("extract_frames           up to date"), std::string::npos) << out;
  // Job errors exit 2 with the key named; bad input exits 3; unknown flags exit 2.
  EXPECT_EQ(
      testing::RunCommand(testing::BinPath("recon") + " run " + job + " --set stages.extract_frames.max_frame=1", &out),
      2);
  EXPECT_NE(out.find("did you mean 'max_frames'"), std::string::npos) << out;
  testing::WriteText(d / "bad.yaml",
                     "schema_version: 1\nsessions:\n  - {name: x, source: tum, path: " + d.path() + "}\n");
  EXPECT_EQ(
      testing::RunCommand(testing::BinPath("recon-extract-frames") + " --job " + (d / "bad.yaml") + " --quiet", &out),
      3)
      << out;
  EXPECT_NE(out.find("rgb.txt"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(testing::BinPath("recon") + " run " + job + " --bogus", &out), 2);
  EXPECT_EQ(testing::RunCommand(testing::BinPath("recon-extract-frames") + " --version", &out), 0);
  EXPECT_NE(out.find("rgbd-recon"), std::string::npos);
}

}  // namespace
}  // namespace recon
