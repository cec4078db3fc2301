// filter_correspondences + align_pairs end to end on synthetic sessions with exact ground truth:
// per-pair accuracy, the chained trajectory and its evaluation, per-filter counts, pictures,
// failed pairs recorded with a reason, determinism across thread counts.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "pipeline/correspondence/corr_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/registration/edge_file.h"
#include "pipeline/driver/job_runner.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

int Recon(const std::string& args, std::string* out) { return testing::RunRecon(args, out); }
std::string WriteJob(const testing::TempDir& d, const std::string& synthetic, const std::string& stages = "",
                     const std::string& session_keys = "") {
  return testing::WriteSyntheticJob(d, synthetic, stages, session_keys);
}

TEST(OdometryChain, NoiseFreeSyntheticPairsAreExact) {
  testing::TempDir d;
  // The session's sensor noise says what it is here: exact depth (the default, Kinect depth noise,
  // would rather trust the keypoints' sub-pixel positions, 0.17 mm off).
  const std::string job = WriteJob(d, "{preset: middle, trajectory: loop, num_frames: 6, step_m: 0.02, step_deg: 1.0}",
                                   "", "sensor_noise: {depth_sigma_coeff_per_m: 0, depth_sigma_min_m: 1.0e-4}");
  std::string out;
  ASSERT_EQ(Recon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  const FrameIndex idx = ReadFrameIndex(d / "ws/s/10_frames/frames.idx");
  const auto edges = ReadEdgeFile(d / "ws/s/40_pairwise/edges.bin");
  ASSERT_EQ(edges.size(), 5u);
  for (const PairEdge& e : edges) {
    ASSERT_TRUE(e.ok) << e.reason;
    const Rigid3d truth = idx.frames[e.pair.j].world_from_cam.Inverse() * idx.frames[e.pair.i].world_from_cam;
    const Rigid3d err = truth.Inverse() * e.j_from_i;
    EXPECT_LT(err.AngleRad() * 180 / M_PI, 0.01) << e.pair.i;
    EXPECT_LT(err.translation.norm(), 1e-4) << e.pair.i;
    // Information: symmetric, positive definite (rank 6 from many points).
    EXPECT_LT((e.information - e.information.transpose()).norm(), 1e-6 * e.information.norm());
    EXPECT_EQ(InformationRank(e.information), 6);
  }
  // The chained odometry matches the reference up to the ATE alignment.
  const std::string metrics = testing::ReadText(d / "ws/s/40_pairwise/metrics.json");
  EXPECT_NE(metrics.find("\"ate\""), std::string::npos);
  const auto traj = ReadTumTrajectory(d / "ws/s/40_pairwise/trajectory.tum");
  ASSERT_EQ(traj.size(), 6u);
  EXPECT_TRUE(FileExists(d / "ws/s/40_pairwise/trajectory_top.png"));
  // Per-filter counts: a header with every step, one row per pair.
  std::ifstream stats(d / "ws/s/30_correspondences/stats.csv");
  std::string header;
  std::getline(stats, header);
  for (const char* col : {"after_angle", "after_lift", "after_distance", "after_area", "after_curvature",
                          "after_ransac", "match_us", "ransac_us"})
    EXPECT_NE(header.find(col), std::string::npos) << col;
  EXPECT_TRUE(FileExists(d / "ws/s/30_correspondences/pictures/000000_000001.png"));
  // Against the exact reference poses every kept correspondence is a true inlier.
  const Manifest m = ReadManifest(d / "ws/s/30_correspondences");
  EXPECT_EQ(m.counts.at("quality_pairs"), 5);
  EXPECT_GT(m.counts.at("quality_kept_true"), 5 * 100);
  EXPECT_LE(m.counts.at("quality_kept_false"), m.counts.at("quality_kept_true") / 100);
  EXPECT_TRUE(FileExists(d / "ws/s/30_correspondences/quality.csv"));
}

TEST(OdometryChain, CaptureTimingCompensationUndoesADepthDelay) {
  // Each depth image rendered up to 15 ms off its colour image, as TUM fr1 records them, while the
  // camera turns about 2 deg per frame: the odometry with compensation is much closer to the truth.
  testing::TempDir d;
  const std::string job = WriteJob(d,
                                   "{preset: middle, trajectory: trail, num_frames: 30, step_deg: 2.0, "
                                   "noise: {enabled: true}, depth_delay_max_s: 0.015}");
  std::string out;
  ASSERT_EQ(
      Recon("run " + job + " --until align_pairs --quiet --set stages.align_pairs.capture_timing.compensate=false",
            &out),
      0)
      << out;
  const double off = testing::AteRmseFromJson(testing::ReadText(d / "ws/s/40_pairwise/metrics.json"));
  ASSERT_EQ(Recon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  const double on = testing::AteRmseFromJson(testing::ReadText(d / "ws/s/40_pairwise/metrics.json"));
  EXPECT_LT(on, 0.8 * off) << "ATE RMSE without " << off << " m, with " << on << " m";
  // The frame index carries each depth image's own timestamp; every frame with a delay of at least
  // min_delay_s (0.5 ms) was compensated.
  const FrameIndex idx = ReadFrameIndex(d / "ws/s/10_frames/frames.idx");
  int delayed = 0;
  for (const FrameEntry& e : idx.frames) {
    EXPECT_LE(std::abs(e.depth_timestamp_ns - e.timestamp_ns), 15000000);
    delayed += std::abs(e.depth_timestamp_ns - e.timestamp_ns) >= 500000;
  }
  EXPECT_GT(delayed, 20);
  EXPECT_EQ(ReadManifest(d / "ws/s/40_pairwise").counts.at("frames_capture_timing_compensated"), delayed);
}

TEST(OdometryChain, ReadmittedMatchesLowerTheError) {
  // Noisy synthetic trail: RANSAC's kept gate (1.4 cm, as in the default job) sets aside correct
  // far matches; readmitting the ones consistent with the first fit under the noise model lowers
  // the odometry error against the exact ground truth.
  testing::TempDir d;
  const std::string job = WriteJob(d, "{preset: middle, trajectory: trail, num_frames: 40, noise: {enabled: true}}",
                                   "  filter_correspondences: {filters: {ransac: {kept_max_residual_m: 0.014}}}\n");
  std::string out;
  ASSERT_EQ(Recon("run " + job + " --until align_pairs --quiet --set stages.align_pairs.readmit.enabled=false", &out),
            0)
      << out;
  const double off = testing::AteRmseFromJson(testing::ReadText(d / "ws/s/40_pairwise/metrics.json"));
  EXPECT_EQ(ReadManifest(d / "ws/s/40_pairwise").counts.at("correspondences_readmitted"), 0);
  ASSERT_EQ(Recon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  const double on = testing::AteRmseFromJson(testing::ReadText(d / "ws/s/40_pairwise/metrics.json"));
  EXPECT_GT(ReadManifest(d / "ws/s/40_pairwise").counts.at("correspondences_readmitted"), 100);
  EXPECT_LT(on, off) << "ATE RMSE without " << off << " m, with " << on << " m";
}

TEST(OdometryChain, ByteIdenticalWithOneAndTwoThreads) {
  testing::TempDir a, b;
  const std::string syn = "{preset: near, trajectory: trail, num_frames: 4, noise: {enabled: true}}";
  const std::string ja = WriteJob(a, syn), jb = WriteJob(b, syn);
  std::string out;
  ASSERT_EQ(Recon("run " + ja + " --until align_pairs --threads 1 --quiet", &out), 0) << out;
  ASSERT_EQ(Recon("run " + jb + " --until align_pairs --threads 2 --quiet", &out), 0) << out;
  for (const std::string f : {"30_correspondences/000000_000001.corr", "30_correspondences/000002_000003.corr",
                              "30_correspondences/stats.csv", "40_pairwise/edges.bin", "40_pairwise/trajectory.tum"}) {
    if (f == "30_correspondences/stats.csv") continue;  // holds timings
    EXPECT_EQ(Sha256File(a / ("ws/s/" + f)), Sha256File(b / ("ws/s/" + f))) << f;
  }
}

TEST(OdometryChain, FailedPairIsRecordedAndBridged) {
  testing::TempDir d;
  // min_matches far above what any pair has: every pair fails with a reason code, the stage
  // records them, and with max_failed_fraction 1 the chain is bridged by constant velocity.
  const std::string job =
      WriteJob(d, "{preset: far, trajectory: trail, num_frames: 3}",
               "  filter_correspondences: {filters: {min_matches: 100000}, max_failed_fraction: 1.0}\n"
               "  align_pairs: {max_failed_fraction: 1.0, fallback: constant_velocity}\n");
  std::string out;
  ASSERT_EQ(Recon("run " + job + " --until align_pairs --quiet", &out), 0) << out;
  const PairCorrespondences c = ReadCorrFile(d / "ws/s/30_correspondences/000000_000001.corr");
  EXPECT_EQ(c.status, PairStatus::kTooFewMatches);
  const auto edges = ReadEdgeFile(d / "ws/s/40_pairwise/edges.bin");
  ASSERT_EQ(edges.size(), 2u);
  EXPECT_FALSE(edges[0].ok);
  EXPECT_EQ(edges[0].reason, "too_few_matches");
  EXPECT_NE(testing::ReadText(d / "ws/s/40_pairwise/trajectory.tum").find("bridged: frame 1"), std::string::npos);
  // With the default threshold and no depth-only fallback downstream the same failures fail the
  // stage: exit 1, no manifest.
  const std::string job2 = WriteJob(d, "{preset: far, trajectory: trail, num_frames: 3}",
                                    "  filter_correspondences: {filters: {min_matches: 100000}}\n"
                                    "  align_pairs: {fallback: constant_velocity}\n");
  EXPECT_EQ(Recon("run " + job2 + " --until align_pairs --quiet", &out), 1) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/30_correspondences/manifest.yaml"));
  // With align_pairs' default icp fallback they are left to it: the stage completes and says so.
  const std::string job3 = WriteJob(d, "{preset: far, trajectory: trail, num_frames: 3}",
                                    "  filter_correspondences: {filters: {min_matches: 100000}}\n");
  EXPECT_EQ(Recon("run " + job3 + " --until filter_correspondences", &out), 0) << out;
  EXPECT_TRUE(FileExists(d / "ws/s/30_correspondences/manifest.yaml"));
  EXPECT_NE(out.find("left to align_pairs' depth-only fallback"), std::string::npos) << out;
}

TEST(OdometryChain, FailedPairIsRescuedByIcpOrBridged) {
  // Every feature pair fails; the default fallback aligns the pair from the last measured step
  // (none yet: identity) densely by colour and depth (align_pairs hybrid), or, with the hybrid
  // off, by depth-only ICP; either result is close to the true motion.
  testing::TempDir d;
  const std::string job =
      WriteJob(d, "{preset: middle, trajectory: trail, num_frames: 4, noise: {enabled: true}}",
               "  filter_correspondences: {filters: {min_matches: 100000}, max_failed_fraction: 1.0}\n"
               "  align_pairs: {max_failed_fraction: 1.0}\n");
  std::string out;
  for (const bool hybrid : {true, false}) {
    ASSERT_EQ(Recon("run " + job + " --until align_pairs --quiet --set stages.align_pairs.hybrid.enabled=" +
                        (hybrid ? "true" : "false"),
                    &out),
              0)
        << out;
    const FrameIndex idx = ReadFrameIndex(d / "ws/s/10_frames/frames.idx");
    const auto edges = ReadEdgeFile(d / "ws/s/40_pairwise/edges.bin");
    ASSERT_EQ(edges.size(), 3u);
    for (const PairEdge& e : edges) {
      ASSERT_TRUE(e.ok) << e.reason;
      EXPECT_EQ(e.method.rfind(hybrid ? "dense rgbd from " : "icp rescue", 0), 0u) << e.method;
      const Rigid3d truth = idx.frames[e.pair.j].world_from_cam.Inverse() * idx.frames[e.pair.i].world_from_cam;
      const Rigid3d err = truth.Inverse() * e.j_from_i;
      EXPECT_LT(err.AngleRad() * 180 / M_PI, 0.5) << e.pair.i;  // depth alone, walls and boxes: less than features
      EXPECT_LT(err.translation.norm(), 0.01) << e.pair.i;
    }
    const Manifest m = ReadManifest(d / "ws/s/40_pairwise");
    EXPECT_EQ(m.counts.at("pairs_rescued_by_icp"), hybrid ? 0 : 3);
    EXPECT_EQ(m.counts.at("pairs_failed_aligned_by_dense"), hybrid ? 3 : 0);
  }
  // An acceptance test nothing can pass: the pairs stay failed, with both reasons, and are bridged.
  ASSERT_EQ(
      Recon("run " + job + " --until align_pairs --quiet --set stages.align_pairs.icp_rescue.min_fitness=1.0", &out), 0)
      << out;
  const auto rejected = ReadEdgeFile(d / "ws/s/40_pairwise/edges.bin");
  EXPECT_FALSE(rejected[0].ok);
  EXPECT_NE(rejected[0].reason.find("too_few_matches; icp_rescue_rejected (fitness"), std::string::npos)
      << rejected[0].reason;
  EXPECT_NE(testing::ReadText(d / "ws/s/40_pairwise/trajectory.tum").find("bridged: frame 1"), std::string::npos);
}

// Frames are prepared lazily (at their first pair) in filter_correspondences: a corrupt feature
// file in the middle of the session still fails the stage with an error naming that file, leaves
// no manifest (the stage stays incomplete), and once cache_features has recomputed the file
// (forced: its manifest does not re-read its outputs) the stage runs.
TEST(OdometryChain, CorruptFeatureFileFailsTheFilterStageNamingIt) {
  testing::TempDir d;
  const std::string job = WriteJob(d, "{preset: middle, trajectory: trail, num_frames: 6}");
  std::string out;
  ASSERT_EQ(Recon("run " + job + " --until cache_features --quiet", &out), 0) << out;
  const std::string feat = d / "ws/s/20_features/000003.feat";
  std::string bytes = testing::ReadText(feat);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x40);
  {
    std::ofstream f(feat, std::ios::binary | std::ios::trunc);
    f << bytes;
  }
  EXPECT_NE(Recon("run " + job + " --only filter_correspondences --quiet", &out), 0) << out;
  EXPECT_NE(out.find("000003.feat"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(d / "ws/s/30_correspondences/manifest.yaml"));
  ASSERT_EQ(Recon("run " + job + " --only cache_features --force --quiet", &out), 0) << out;
  ASSERT_EQ(Recon("run " + job + " --only filter_correspondences --quiet", &out), 0) << out;
  EXPECT_TRUE(FileExists(d / "ws/s/30_correspondences/manifest.yaml"));
}

TEST(OdometryChain, BadFilterOrderIsAJobError) {
  testing::TempDir d;
  const std::string job =
      WriteJob(d, "{num_frames: 2}", "  filter_correspondences: {filters: {steps: [distance, lift]}}\n");
  std::string out;
  EXPECT_EQ(Recon("run " + job + " --quiet", &out), 2) << out;
  EXPECT_NE(out.find("stages.filter_correspondences.filters.steps"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
