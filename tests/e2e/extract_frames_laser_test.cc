// Laser sessions through extract_frames and cache_features: a synthetic tilting 2-D laser session
// (exact poses) and the shared 3DTK scans: range EXR, bearing-angle PNG where the colour goes,
// float BA, mask, per-pixel points and beams, reference poses, laser.yaml; SURF on the BA image.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/driver/job_runner.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/sources/range_image.h"
#include "stages/cache_features/cache_features.h"
#include "stages/extract_frames/extract_frames.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

StageReport RunOne(const StageDef& def, const std::string& folder, const std::string& job_file) {
  const JobSpec job = LoadCheckedJob(job_file, {});
  StageContext ctx;
  ctx.job = &job;
  ctx.session = &job.sessions[0];
  ctx.session_dir = job.SessionDir(*ctx.session);
  ctx.stage_dir = JoinPath(ctx.session_dir, folder);
  ctx.threads = 2;
  ctx.quiet = true;
  return RunStage(def, ctx);
}

std::vector<float> ReadF32(const std::string& path) {
  const std::vector<uint8_t> b = ReadFileBytes(path);
  std::vector<float> v(b.size() / 4);
  std::memcpy(v.data(), b.data(), v.size() * 4);
  return v;
}

TEST(ExtractFramesLaser, SyntheticTiltingLaserSession) {
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: las\n    source: synthetic_laser\n"
                     "    synthetic: {preset: middle, trajectory: trail, num_frames: 3, step_m: 0.1}\n"
                     "    synthetic_laser: {sensor: tilting_2d, people: 1}\n");
  const StageReport r = RunOne(ExtractFramesStage(), "10_frames", job);
  ASSERT_EQ(r.status, StageStatus::kOk) << r.summary;
  const std::string dir = d / "ws/las/10_frames";
  const FrameIndex idx = ReadFrameIndex(dir + "/frames.idx");
  ASSERT_EQ(idx.frames.size(), 3u);
  EXPECT_EQ(idx.intrinsics.width, 360);
  EXPECT_EQ(idx.intrinsics.height, 150);
  const std::string laser = ReadFileToString(dir + "/laser.yaml");
  EXPECT_NE(laser.find("sensor: laser"), std::string::npos);
  EXPECT_NE(laser.find("layout: organised"), std::string::npos);
  // Reference poses: frame 0 the world, the trail moves 0.1 m per frame.
  const std::vector<StampedPose> ref = ReadTumTrajectory(dir + "/reference.tum");
  ASSERT_EQ(ref.size(), 3u);
  EXPECT_NEAR(ref[2].world_from_cam.translation.norm(), 0.2, 1e-6);
  EXPECT_EQ(ref[1].timestamp_s, 1.0);  // index in seconds
  // The range image, the points and the beams agree: point = range * beam where valid.
  const cv::Mat range = ReadDepthExr(dir + "/depth/000001.exr");
  ASSERT_EQ(range.rows, 150);
  const std::vector<float> pts = ReadF32(dir + "/laser/000001.points.f32"),
                           beams = ReadF32(dir + "/laser/000001.beams.f32");
  ASSERT_EQ(pts.size(), 150u * 360 * 3);
  const cv::Mat mask = cv::imread(dir + "/laser/000001.mask.png", cv::IMREAD_UNCHANGED);
  int valid = 0;
  for (int i = 0; i < 150 * 360; ++i) {
    const float rr = range.at<float>(i / 360, i % 360);
    if (mask.at<uint8_t>(i / 360, i % 360) == 0) {
      EXPECT_EQ(rr, 0.f);
      continue;
    }
    ++valid;
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(pts[3 * i + k], rr * beams[3 * i + k], 1e-4);
  }
  EXPECT_GT(valid, 150 * 360 * 9 / 10);
  // The 8-bit BA image is the float one, quantised.
  const cv::Mat ba = ReadDepthExr(dir + "/laser/000001.ba.exr");
  const cv::Mat png = cv::imread(dir + "/color/000001.png", cv::IMREAD_GRAYSCALE);
  EXPECT_LE(std::abs(png.at<uint8_t>(75, 180) - ba.at<float>(75, 180) * 255 / M_PI), 0.5 + 1e-4);
  // Determinism: a second workspace has byte-identical files.
  testing::TempDir d2;
  const std::string job2 = d2 / "job.yaml";
  testing::WriteText(job2, ReadFileToString(job));
  ASSERT_EQ(RunOne(ExtractFramesStage(), "10_frames", job2).status, StageStatus::kOk);
  for (const char* f : {"color/000002.png", "depth/000002.exr", "laser/000002.points.f32", "laser/000002.ba.exr"})
    EXPECT_EQ(Sha256File(dir + "/" + f), Sha256File(d2 / "ws/las/10_frames/" + std::string(f))) << f;
  // SURF finds features on the bearing-angle image.
  const StageReport c = RunOne(CacheFeaturesStage(), "20_features", job);
  ASSERT_EQ(c.status, StageStatus::kOk) << c.summary;
  EXPECT_GT(ReadFeatureFile(d / "ws/las/20_features/000001.feat").features.size(), 100u);
}

TEST(ExtractFramesLaser, Shared3dtkScansThroughCacheFeatures) {
  RECON_REQUIRE_DATASET(root, "3dtk_slam6d_example_scans");
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: corridor\n    source: uos\n"
                     "    path: " +
                         root + "\n");
  const StageReport r = RunOne(ExtractFramesStage(), "10_frames", job);
  ASSERT_EQ(r.status, StageStatus::kOk) << r.summary;
  const std::string dir = d / "ws/corridor/10_frames";
  const FrameIndex idx = ReadFrameIndex(dir + "/frames.idx");
  ASSERT_EQ(idx.frames.size(), 3u);
  EXPECT_EQ(idx.intrinsics.width, 360);
  EXPECT_EQ(idx.intrinsics.height, 226);
  const uint32_t no_returns[3] = {1481, 1313, 1618};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(idx.frames[i].valid_depth_pixels, 81360 - no_returns[i]);
    EXPECT_TRUE(idx.frames[i].has_pose);
  }
  EXPECT_NEAR(idx.frames[1].world_from_cam.translation.z(), 1.568, 0.01);
  const StageReport c = RunOne(CacheFeaturesStage(), "20_features", job);
  ASSERT_EQ(c.status, StageStatus::kOk) << c.summary;
  for (int i = 0; i < 3; ++i) {
    const size_t n =
        ReadFeatureFile(d / ("ws/corridor/20_features/00000" + std::to_string(i) + ".feat")).features.size();
    EXPECT_GT(n, 300u) << i;  // the paper: about 400 per scan
    std::printf("3DTK scan %d: %zu SURF features on the bearing-angle image\n", i, n);
  }
}

}  // namespace
}  // namespace recon
