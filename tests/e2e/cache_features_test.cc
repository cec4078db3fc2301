// cache_features end to end: per-frame .feat files with depth, the content-keyed cache (skip,
// recompute on an option change, recompute a corrupt frame alone), determinism, zero features.
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/core/error.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/manifest.h"
#include "stages/cache_features/cache_features.h"
#include "stages/extract_frames/extract_frames.h"
#include "pipeline/driver/job_runner.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {
namespace fs = std::filesystem;

StageReport RunOne(const StageDef& def, const std::string& folder, const std::string& job_file,
                   const std::vector<std::string>& sets = {}, int threads = 2) {
  const JobSpec job = LoadCheckedJob(job_file, sets);
  StageContext ctx;
  ctx.job = &job;
  ctx.session = &job.sessions[0];
  ctx.session_dir = job.SessionDir(*ctx.session);
  ctx.stage_dir = JoinPath(ctx.session_dir, folder);
  ctx.threads = threads;
  ctx.quiet = true;
  return RunStage(def, ctx);
}

std::string Job(const testing::TempDir& d, const std::string& ws = "ws") {
  const std::string job = d / "job.yaml";
  testing::WriteText(job, "schema_version: 1\njob: {workspace: " + ws +
                              "}\nsessions:\n  - name: syn\n    source: synthetic\n"
                              "    synthetic: {preset: middle, trajectory: trail, num_frames: 4}\n");
  RunOne(ExtractFramesStage(), "10_frames", job);
  return job;
}

TEST(CacheFeatures, WritesFeaturesWithDepthAndCaches) {
  testing::TempDir d;
  const std::string job = Job(d);
  const StageReport r = RunOne(CacheFeaturesStage(), "20_features", job);
  ASSERT_EQ(r.status, StageStatus::kOk) << r.summary;
  const std::string dir = d / "ws/syn/20_features";
  const FeatureFile f = ReadFeatureFile(dir + "/000001.feat");
  EXPECT_EQ(f.frame_id, 1u);
  EXPECT_EQ(f.features.detector, "surf");
  EXPECT_GT(f.features.size(), 300u);
  EXPECT_EQ(f.features.descriptors.cols, 64);
  // Keypoint depth agrees with the extracted depth image at the keypoint, and the 3-D point
  // back-projects through the intrinsics.
  const FrameIndex idx = ReadFrameIndex(d / "ws/syn/10_frames/frames.idx");
  const Frame fr = LoadExtractedFrame(d / "ws/syn/10_frames", idx, idx.frames[1]);
  size_t with_depth = 0;
  for (size_t i = 0; i < f.features.size(); ++i) {
    if (!f.features.HasDepth(i)) continue;
    ++with_depth;
    const Keypoint& k = f.features.keypoints[i];
    const Eigen::Vector3d p = fr.intrinsics.Backproject(k.x, k.y, f.features.depth_m[i]);
    EXPECT_LT((p.cast<float>() - f.features.points_cam[i]).norm(), 1e-4f);
  }
  EXPECT_GT(with_depth, f.features.size() * 9 / 10);  // noise-free synthetic: nearly all have depth
  // Without descriptors (align_pairs' read): the same keypoints, depths and points, a 0 x 64 matrix.
  const FeatureFile g = ReadFeatureFile(dir + "/000001.feat", /*with_descriptors=*/false);
  ASSERT_EQ(g.features.size(), f.features.size());
  EXPECT_EQ(g.features.descriptors.rows, 0);
  EXPECT_EQ(g.features.descriptors.cols, 64);
  EXPECT_EQ(g.features.descriptors.type(), CV_32F);
  for (size_t i = 0; i < f.features.size(); ++i) {
    EXPECT_EQ(g.features.keypoints[i].x, f.features.keypoints[i].x);
    EXPECT_EQ(g.features.depth_m[i], f.features.depth_m[i]);
    EXPECT_EQ(g.features.points_cam[i], f.features.points_cam[i]);
  }

  // Rerun: up to date. Forced stage run with the same options: every frame from the cache.
  EXPECT_EQ(RunOne(CacheFeaturesStage(), "20_features", job).status, StageStatus::kUpToDate);
  // A changed detector option recomputes every frame; the manifest digest changes (later stages stale).
  const std::string before = ReadManifest(dir).digest;
  const StageReport changed =
      RunOne(CacheFeaturesStage(), "20_features", job, {"stages.cache_features.detector.max_keypoints=200"});
  EXPECT_EQ(changed.manifest.timings_s.at("frames_reused"), 0);
  EXPECT_NE(ReadManifest(dir).digest, before);
  EXPECT_LE(ReadFeatureFile(dir + "/000002.feat").features.size(), 200u);
  // Back to the defaults, with one .feat corrupted: only that frame is recomputed... after the
  // others are recomputed once for the option change, so corrupt then rerun the same options.
  RunOne(CacheFeaturesStage(), "20_features", job);
  std::string bytes = ReadFileToString(dir + "/000003.feat");
  bytes[bytes.size() / 2] ^= 0x55;
  WriteFileAtomic(dir + "/000003.feat", bytes);
  const StageReport again =
      RunOne(CacheFeaturesStage(), "20_features", job, {"stages.cache_features.depth_window_px=2"});
  // Same resolved options (2 is the default) -> up to date by manifest; force through the key check:
  EXPECT_EQ(again.status, StageStatus::kUpToDate);
  JobSpec j = LoadCheckedJob(job, {});
  StageContext ctx{&j, &j.sessions[0], j.SessionDir(j.sessions[0]), dir, 2, true, true};
  const std::string before_forced = ReadManifest(dir).digest;
  const StageReport forced = RunStage(CacheFeaturesStage(), ctx);
  EXPECT_EQ(forced.manifest.timings_s.at("frames_reused"), 3);
  // The same content: the same digest (the timings and the cache/computed column are not in it), so
  // later stages stay up to date.
  EXPECT_EQ(ReadManifest(dir).digest, before_forced);
  EXPECT_EQ(forced.manifest.outputs.count("features_timing.tsv"), 0u);
  EXPECT_NE(ReadFileToString(dir + "/features_timing.tsv").find("\tcache\n"), std::string::npos);
  EXPECT_NO_THROW(ReadFeatureFile(dir + "/000003.feat"));
}

TEST(CacheFeatures, ByteIdenticalWithOneAndTwoThreads) {
  testing::TempDir a, b;
  const std::string ja = Job(a), jb = Job(b);
  for (const std::string det : {"surf", "orb"}) {
    RunOne(CacheFeaturesStage(), "20_features", ja, {"stages.cache_features.detector.type=" + det}, 1);
    RunOne(CacheFeaturesStage(), "20_features", jb, {"stages.cache_features.detector.type=" + det}, 2);
    for (int i = 0; i < 4; ++i) {
      const std::string f = "ws/syn/20_features/00000" + std::to_string(i) + ".feat";
      EXPECT_EQ(Sha256File(a / f), Sha256File(b / f)) << det << " " << f;
    }
  }
}

TEST(CacheFeatures, FlatFrameGivesZeroFeaturesNotAnError) {
  testing::TempDir d;
  const std::string src = d / "flat";
  cv::Mat grey(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  cv::Mat depth(480, 640, CV_16UC1, cv::Scalar(5000));
  fs::create_directories(src + "/rgb");
  fs::create_directories(src + "/depth");
  cv::imwrite(src + "/rgb/1.0.png", grey);
  cv::imwrite(src + "/depth/1.0.png", depth);
  testing::WriteText(src + "/associations.txt", "1.0 rgb/1.0.png 1.0 depth/1.0.png\n");
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: flat\n    source: tum\n"
                     "    path: flat\n    camera: {fx: 525, fy: 525, cx: 319.5, cy: 239.5, width: 640, height: 480}\n");
  ASSERT_EQ(RunOne(ExtractFramesStage(), "10_frames", job).status, StageStatus::kOk);
  const StageReport r = RunOne(CacheFeaturesStage(), "20_features", job);
  ASSERT_EQ(r.status, StageStatus::kOk) << r.summary;
  EXPECT_EQ(r.manifest.counts.at("frames_without_features"), 1);
  EXPECT_EQ(ReadFeatureFile(d / "ws/flat/20_features/000000.feat").features.size(), 0u);
}

// Two of four extracted colour images truncated after extraction.
void TruncateTwoFrames(const testing::TempDir& d) {
  for (const char* f : {"000001.png", "000002.png"}) {
    const std::string path = d / (std::string("ws/syn/10_frames/color/") + f);
    const std::string bytes = testing::ReadText(path);
    testing::WriteText(path, bytes.substr(0, bytes.size() / 2));
  }
}

TEST(CacheFeatures, DamagedExtractedFramesAreFoundBeforeUse) {
  testing::TempDir d;
  const std::string job = Job(d);  // 4 frames
  TruncateTwoFrames(d);
  try {
    RunOne(CacheFeaturesStage(), "20_features", job);
    FAIL() << "damaged frames accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("000001.png"), std::string::npos) << e.what();
  }
  // The producing stage is no longer complete, so a plain run recomputes it.
  EXPECT_FALSE(FileExists(d / "ws/syn/10_frames/manifest.yaml"));
  EXPECT_FALSE(FileExists(d / "ws/syn/20_features/manifest.yaml"));
}

TEST(CacheFeatures, FailsAboveMaxFailedFractionOfUnreadableFrames) {
  testing::TempDir d;
  const std::string job = Job(d);  // 4 frames
  TruncateTwoFrames(d);
  // Frames a source delivered unreadable (their manifest vouches for these very bytes).
  Manifest m = ReadManifest(d / "ws/syn/10_frames");
  for (const char* f : {"color/000001.png", "color/000002.png"})
    m.outputs[f] = Sha256File(d / (std::string("ws/syn/10_frames/") + f));
  WriteManifest(d / "ws/syn/10_frames", &m);
  StageReport r = RunOne(CacheFeaturesStage(), "20_features", job);
  EXPECT_EQ(r.status, StageStatus::kFailed) << r.summary;  // 2 of 4 > the default 0.1
  EXPECT_NE(r.summary.find("max_failed_fraction"), std::string::npos) << r.summary;
  EXPECT_FALSE(FileExists(d / "ws/syn/20_features/manifest.yaml"));
  r = RunOne(CacheFeaturesStage(), "20_features", job, {"stages.cache_features.max_failed_fraction=0.5"});
  ASSERT_EQ(r.status, StageStatus::kOk) << r.summary;
  ASSERT_EQ(r.failures.size(), 2u);
  EXPECT_EQ(r.failures[0].reason, "unreadable_frame");
  EXPECT_EQ(r.failures[0].item, 1);
  EXPECT_EQ(r.manifest.counts.at("frames"), 2);
}

TEST(CacheFeatures, MissingFramesStageIsAClearError) {
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(job, "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: syn, source: synthetic}\n");
  std::string out;
  EXPECT_EQ(testing::RunCommand(testing::BinPath("recon-cache-features") + " --job " + job, &out), 3);
  EXPECT_NE(out.find("run stage 'extract_frames' first"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
