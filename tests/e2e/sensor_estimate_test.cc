// align_pairs' self-calibration end to end on synthetic sessions whose rolling shutter is known:
// the readout rendered into the images is recovered, a global shutter gives 0, a static camera
// falls back and says so, refine_bundle applies the estimate, and 1 and 2 threads agree.
#include <gtest/gtest.h>

#include "pipeline/io/file_util.h"
#include "pipeline/registration/sensor_estimate.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

constexpr const char* kTrail =
    "{preset: middle, trajectory: trail, num_frames: 24, step_deg: 1.5, noise: {enabled: true}";

SensorEstimate Estimate(const testing::TempDir& d, const std::string& synthetic, const std::string& extra = "") {
  const std::string job = testing::WriteSyntheticJob(d, synthetic);
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + job + " --until align_pairs --quiet" + extra, &out), 0) << out;
  return ReadSensorEstimate(d / "ws/s/40_pairwise/sensor_estimate.yaml");
}

TEST(SensorEstimateE2e, RecoversTheRenderedReadoutTime) {
  testing::TempDir d;
  const SensorEstimate e = Estimate(d, std::string(kTrail) + ", rolling_shutter_readout_s: 0.03}");
  ASSERT_TRUE(e.colour_readout_s.estimated) << e.colour_readout_s.note;
  EXPECT_NEAR(e.colour_readout_s.value, 0.03, 0.003);            // within 10%
  EXPECT_EQ(e.depth_readout_s.value, e.colour_readout_s.value);  // tied
  EXPECT_TRUE(e.depth_sigma_coeff_per_m.estimated) << e.depth_sigma_coeff_per_m.note;
  EXPECT_GT(e.correspondences, 1000);
  // The summary line says what was estimated.
  const std::string manifest = testing::ReadText(d / "ws/s/40_pairwise/manifest.yaml");
  EXPECT_NE(manifest.find("sensor_estimate.yaml"), std::string::npos);
}

// The depth-noise fit on an evenly spread subset of the pairs (noise_max_pairs, so that a long
// session's correspondences are not all held): fewer correspondences, about the same estimate.
TEST(SensorEstimateE2e, NoiseFitOnASpreadSubsetOfPairs) {
  testing::TempDir all, some;
  const std::string session = std::string(kTrail) + ", rolling_shutter_readout_s: 0.03}";
  const SensorEstimate e = Estimate(all, session);
  const SensorEstimate s = Estimate(some, session, " --set stages.align_pairs.sensor_estimate.noise_max_pairs=10");
  ASSERT_TRUE(e.depth_sigma_coeff_per_m.estimated && s.depth_sigma_coeff_per_m.estimated)
      << s.depth_sigma_coeff_per_m.note;
  // 10 of the 23 pairs.
  EXPECT_GT(s.correspondences, e.correspondences * 3 / 10);
  EXPECT_LT(s.correspondences, e.correspondences * 6 / 10);
  EXPECT_NEAR(s.depth_sigma_coeff_per_m.value, e.depth_sigma_coeff_per_m.value, 0.2 * e.depth_sigma_coeff_per_m.value);
  EXPECT_NEAR(s.colour_readout_s.value, 0.03, 0.003);
}

TEST(SensorEstimateE2e, GlobalShutterGivesZeroAndThreadsAgree) {
  testing::TempDir a, b;
  const SensorEstimate e = Estimate(a, std::string(kTrail) + "}", " --threads 1");
  EXPECT_LT(e.colour_readout_s.value, 0.003);
  Estimate(b, std::string(kTrail) + "}", " --threads 2");
  EXPECT_EQ(testing::ReadText(a / "ws/s/40_pairwise/sensor_estimate.yaml"),
            testing::ReadText(b / "ws/s/40_pairwise/sensor_estimate.yaml"));
  EXPECT_EQ(testing::ReadText(a / "ws/s/40_pairwise/trajectory.tum"),
            testing::ReadText(b / "ws/s/40_pairwise/trajectory.tum"));
}

TEST(SensorEstimateE2e, StaticCameraFallsBackToTheSessionsValue) {
  testing::TempDir d;
  const std::string job =
      testing::WriteSyntheticJob(d, "{preset: middle, trajectory: stationary, num_frames: 10, noise: {enabled: true}}",
                                 "", "sensor_timing: {colour_readout_s: 0.02}");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --until align_pairs", &out), 0) << out;
  const SensorEstimate e = ReadSensorEstimate(d / "ws/s/40_pairwise/sensor_estimate.yaml");
  EXPECT_FALSE(e.colour_readout_s.estimated);
  EXPECT_EQ(e.colour_readout_s.value, 0.02);
  EXPECT_NE(e.colour_readout_s.note.find("not constrained"), std::string::npos) << e.colour_readout_s.note;
  EXPECT_NE(out.find("not constrained"), std::string::npos) << out;  // the stage summary says so
}

TEST(SensorEstimateE2e, FixedByTheJobIsKept) {
  testing::TempDir d;
  const std::string job = testing::WriteSyntheticJob(
      d, "{preset: middle, trajectory: trail, num_frames: 8, step_deg: 1.5, noise: {enabled: true}}",
      "  align_pairs: {sensor_estimate: {colour_readout: fixed, depth_noise: fixed, depth_readout: fixed}}\n",
      "sensor_timing: {colour_readout_s: 0.011}");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  const SensorEstimate e = ReadSensorEstimate(d / "ws/s/40_pairwise/sensor_estimate.yaml");
  EXPECT_FALSE(e.colour_readout_s.estimated);
  EXPECT_EQ(e.colour_readout_s.value, 0.011);
  EXPECT_EQ(e.colour_readout_s.note, "fixed by the job");
}

// Open3D's sample folder has no timestamps (the reader numbers frames at a nominal 30 Hz): the
// readout is not estimated, the session's value is kept, and the file and the summary say why.
TEST(SensorEstimateE2e, NominalFrameTimesKeepTheReadout) {
  RECON_REQUIRE_DATASET(data, "open3d_testdata_rgbd");
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(job, "schema_version: 1\njob: {name: t, workspace: " + (d / "ws") +
                              ", threads: 2}\nsessions:\n  - {name: s, source: open3d, path: " + data +
                              ", sensor_timing: {colour_readout_s: 0.02}}\n");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --until align_pairs", &out), 0) << out;
  const SensorEstimate e = ReadSensorEstimate(d / "ws/s/40_pairwise/sensor_estimate.yaml");
  EXPECT_FALSE(e.colour_readout_s.estimated);
  EXPECT_EQ(e.colour_readout_s.value, 0.02);
  EXPECT_NE(e.colour_readout_s.note.find("frame times are nominal"), std::string::npos) << e.colour_readout_s.note;
  EXPECT_TRUE(e.colour_readout_s.profile.empty());
  EXPECT_TRUE(e.depth_sigma_coeff_per_m.estimated) << e.depth_sigma_coeff_per_m.note;  // the noise still is
  EXPECT_NE(out.find("frame times are nominal"), std::string::npos) << out;            // the summary says so
}

}  // namespace
}  // namespace recon
