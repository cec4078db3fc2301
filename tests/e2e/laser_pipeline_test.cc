// Laser sessions through all six stages: a synthetic tilting 2-D laser trail (exact poses, 1 cm
// range noise), the same without usable features (global registration in align_pairs), and the
// shared 3DTK scans against slam6d's .frames. Checks the artifacts RGB-D writes
// (40_pairwise/trajectory.tum, 50_refined/trajectory.tum, 60_map/map.ply), the laser notes (sensor
// estimate, skipped filter steps, no BA) and the accuracy of odometry and global relaxation.
// The 3DTK test is SKIPPED when ../shared/data/3dtk_slam6d_example_scans is absent.
// These binaries link global registration (PCL FPFH) next to PCL ICP: the process that crashed
// when the Eigen alignment of this build and of PCL's libraries differed (top CMakeLists).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "pipeline/core/error.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/ply.h"
#include "pipeline/io/tum_trajectory.h"
#include "stages/align_pairs/align_pairs.h"
#include "stages/align_pairs/align_pairs_options.h"
#include "stages/cache_features/cache_features.h"
#include "stages/extract_frames/extract_frames.h"
#include "stages/filter_correspondences/filter_correspondences.h"
#include "stages/fuse_map/fuse_map.h"
#include "stages/refine_bundle/refine_bundle.h"
#include "tests/support/feature_points.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// Runs the six stages in order on the job's first session; returns the session folder.
std::string RunSixStages(const std::string& job_file, const std::vector<std::string>& overrides = {}) {
  const JobSpec job = LoadCheckedJob(job_file, overrides);
  const StageDef* defs[] = {&ExtractFramesStage(), &CacheFeaturesStage(), &FilterCorrespondencesStage(),
                            &AlignPairsStage(),    &RefineBundleStage(),  &FuseMapStage()};
  for (const StageDef* def : defs) {
    StageContext ctx;
    ctx.job = &job;
    ctx.session = &job.sessions[0];
    ctx.session_dir = job.SessionDir(*ctx.session);
    ctx.stage_dir = JoinPath(ctx.session_dir, Identity(def->id).folder);
    ctx.threads = 2;
    ctx.quiet = true;
    const StageReport r = RunStage(*def, ctx);
    EXPECT_EQ(r.status, StageStatus::kOk) << Identity(def->id).name << ": " << r.summary;
    std::printf("%s: %s\n", Identity(def->id).name.c_str(), r.summary.c_str());
  }
  return job.SessionDir(job.sessions[0]);
}

struct Errors {
  double max_step_cm = 0, max_step_deg = 0;  // consecutive relative motions against the reference
  double max_position_cm = 0, rmse_position_cm = 0;
};

// est and ref: same frames, same order, first frame the world in both.
Errors Compare(const std::vector<StampedPose>& est, const std::vector<StampedPose>& ref) {
  Errors e;
  EXPECT_EQ(est.size(), ref.size());
  const size_t n = std::min(est.size(), ref.size());
  double sum2 = 0;
  for (size_t k = 0; k < n; ++k) {
    EXPECT_NEAR(est[k].timestamp_s, ref[k].timestamp_s, 1e-6);
    const double d = (est[k].world_from_cam.translation - ref[k].world_from_cam.translation).norm() * 100;
    e.max_position_cm = std::max(e.max_position_cm, d);
    sum2 += d * d;
    if (k == 0) continue;
    const Rigid3d step_est = est[k - 1].world_from_cam.Inverse() * est[k].world_from_cam;
    const Rigid3d step_ref = ref[k - 1].world_from_cam.Inverse() * ref[k].world_from_cam;
    const Rigid3d err = step_ref.Inverse() * step_est;
    e.max_step_cm = std::max(e.max_step_cm, err.translation.norm() * 100);
    e.max_step_deg = std::max(e.max_step_deg, err.AngleRad() * 180 / M_PI);
  }
  e.rmse_position_cm = n ? std::sqrt(sum2 / n) : 0;
  return e;
}

void Print(const char* what, const Errors& e) {
  std::printf("%s: scan-to-scan max %.3f cm / %.4f deg; position max %.3f cm, RMSE %.3f cm\n", what, e.max_step_cm,
              e.max_step_deg, e.max_position_cm, e.rmse_position_cm);
}

TEST(LaserPipeline, SyntheticTrailThroughAllStages) {
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: las\n    source: synthetic_laser\n"
                     "    synthetic: {preset: middle, trajectory: trail, num_frames: 8, step_m: 0.1}\n"
                     "    synthetic_laser: {sensor: tilting_2d, range_sigma_m: 0.01}\n");
  const std::string s = RunSixStages(job);
  for (const char* f : {"40_pairwise/trajectory.tum", "50_refined/trajectory.tum", "60_map/map.ply"})
    ASSERT_TRUE(FileExists(s + "/" + f)) << f;
  // The laser paths say what they skipped and why.
  EXPECT_NE(ReadFileToString(s + "/40_pairwise/sensor_estimate.yaml").find("laser session"), std::string::npos);
  EXPECT_NE(ReadFileToString(s + "/30_correspondences/laser_skipped_steps.tsv").find("angle\t"), std::string::npos);
  EXPECT_NE(ReadFileToString(s + "/50_refined/laser.yaml").find("bundle_adjustment: skipped"), std::string::npos);
  const std::vector<StampedPose> ref = ReadTumTrajectory(s + "/10_frames/reference.tum");
  const std::vector<StampedPose> odo = ReadTumTrajectory(s + "/40_pairwise/trajectory.tum");
  const std::vector<StampedPose> fin = ReadTumTrajectory(s + "/50_refined/trajectory.tum");
  ASSERT_EQ(ref.size(), 8u);
  const Errors eo = Compare(odo, ref), ef = Compare(fin, ref);
  Print("synthetic trail, odometry", eo);
  Print("synthetic trail, refined", ef);
  // The figure for 1 cm range noise: scan-to-scan <= 1 cm and <= 0.2 degrees.
  EXPECT_LE(ef.max_step_cm, 1.0);
  EXPECT_LE(ef.max_step_deg, 0.2);
  EXPECT_LE(ef.max_position_cm, 3.0);
  // Global relaxation (the default) re-matches every overlapping pair: it must not end where the
  // odometry chain ended.
  EXPECT_NE(ReadFileToString(s + "/50_refined/laser.yaml").find("method: global relaxation"), std::string::npos);
  EXPECT_LT(ef.rmse_position_cm, eo.rmse_position_cm);
  // Keypoints carry their pixel's own point (AttachLaserPoints): its norm is the range stored as
  // depth; a pinhole back-projection through the nominal intrinsics would not be.
  const FeatureSet f = ReadFeatureFile(s + "/20_features/000001.feat").features;
  size_t with_depth = 0;
  for (size_t k = 0; k < f.size(); ++k) {
    if (!f.HasDepth(k)) continue;
    ++with_depth;
    ASSERT_NEAR(f.points_cam[k].norm(), f.depth_m[k], 1e-4) << k;
  }
  EXPECT_GT(with_depth, f.size() * 9 / 10);
  const PointCloud map = ReadPlyPointCloud(s + "/60_map/map.ply");
  EXPECT_GT(map.size(), 10000u);
}

// Three keypoints per scan: no feature fit, every pair of filter_correspondences fails, and
// align_pairs must register the scans by global registration (no initial guess) and ICP.
TEST(LaserPipeline, GlobalRegistrationWhereFeaturesFail) {
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: las\n    source: synthetic_laser\n"
                     "    synthetic: {preset: middle, trajectory: trail, num_frames: 4, step_m: 0.1}\n"
                     "    synthetic_laser: {sensor: tilting_2d, range_sigma_m: 0.01}\n"
                     "stages:\n  cache_features: {detector: {max_keypoints: 3}}\n"
                     "  filter_correspondences: {max_failed_fraction: 1}\n");
  const std::string s = RunSixStages(job);
  const Manifest m = ReadManifest(s + "/40_pairwise");
  EXPECT_EQ(m.counts.at("pairs_by_global_registration"), 3);
  EXPECT_EQ(m.counts.at("pairs_failed"), 0);
  const std::vector<StampedPose> ref = ReadTumTrajectory(s + "/10_frames/reference.tum");
  const Errors eo = Compare(ReadTumTrajectory(s + "/40_pairwise/trajectory.tum"), ref);
  Print("synthetic trail, no features, odometry by global registration", eo);
  EXPECT_LE(eo.max_step_cm, 1.0);
  EXPECT_LE(eo.max_step_deg, 0.5);
}

// The laser keys of align_pairs are checked once and named in full.
TEST(LaserPipeline, LaserAlignOptionsNameTheirKeys) {
  auto key_of = [](const AlignPairsOptions& o) {
    try {
      o.Check();
    } catch (const ConfigError& e) {
      return e.key();
    }
    return std::string();
  };
  AlignPairsOptions o;
  EXPECT_EQ(key_of(o), "");
  o.laser.radius_schedule_voxels = {};
  EXPECT_EQ(key_of(o), "stages.align_pairs.laser.radius_schedule_voxels");
  o.laser.radius_schedule_voxels = {4, 0};
  EXPECT_EQ(key_of(o), "stages.align_pairs.laser.radius_schedule_voxels");
  o = AlignPairsOptions();
  o.laser.points.radius_schedule_m = {-0.05};
  EXPECT_EQ(key_of(o), "stages.align_pairs.laser.points.radius_schedule_m");
  o = AlignPairsOptions();
  o.laser.points.global.feature_radius_m = 0.1;  // not above the normal radius
  EXPECT_EQ(key_of(o), "stages.align_pairs.laser.points.global.feature_radius_m");
}

// Sparse feature-point images (seed 001: ~300 points from a stereo camera; tests/support/
// feature_points.h) as a `points` session of two images, the second turned by angle_deg and
// moved: no feature matches and no odometry, so align_pairs must register the pair by global
// registration alone. Returns 40_pairwise/trajectory.tum's pose of the second image and writes
// b_from_a into *truth.
Rigid3d SparsePointsPairThroughAllStages(const testing::TempDir& d, const std::string& name, double angle_deg,
                                         uint64_t seed, Rigid3d* truth, Manifest* align_manifest) {
  *truth = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * M_PI / 180, Eigen::Vector3d(0.2, -0.3, 1.0).normalized())),
      Eigen::Vector3d(0.4, -0.3, 0.1));
  const testing::SparseViewPair views = testing::SparseFeatureViews(seed);
  const std::string folder = d / name;
  MakeDirs(folder);
  for (int k = 0; k < 2; ++k) {
    std::string text = "# x y z, m\n";
    for (const Eigen::Vector3d& p : k == 0 ? views.a : views.b) {
      const Eigen::Vector3d q = k == 0 ? p : (*truth) * p;
      text += fmt::format("{:.6f} {:.6f} {:.6f}\n", q.x(), q.y(), q.z());
    }
    testing::WriteText(folder + fmt::format("/scan{:03d}.txt", k), text);
  }
  const std::string job = d / (name + ".yaml");
  testing::WriteText(job, "schema_version: 1\njob: {workspace: " + name + "_ws}\nsessions:\n  - {name: " + name +
                              ", source: points, path: " + folder +
                              ", laser: {layout: spherical, elevation_min_deg: -90, elevation_max_deg: 90, "
                              "resolution_deg: 1}}\n");
  const std::string s = RunSixStages(job);
  *align_manifest = ReadManifest(s + "/40_pairwise");
  const std::vector<StampedPose> odo = ReadTumTrajectory(s + "/40_pairwise/trajectory.tum");
  EXPECT_EQ(odo.size(), 2u);
  return odo.size() == 2 ? odo[1].world_from_cam : Rigid3d();
}

TEST(LaserPipeline, SparsePointSets28And134DegreesWithoutInitialGuess) {
  testing::TempDir d;
  for (const auto& [angle, seed] : {std::pair<double, uint64_t>{28.0, 3}, {134.0, 4}}) {
    Rigid3d truth;
    Manifest m;
    const Rigid3d world_from_b =
        SparsePointsPairThroughAllStages(d, fmt::format("points{:.0f}", angle), angle, seed, &truth, &m);
    EXPECT_EQ(m.counts["pairs_failed"], 0) << angle;
    EXPECT_EQ(m.counts["pairs_by_global_registration"], 1) << angle;
    const Rigid3d err = truth * world_from_b;  // identity when world_from_b = truth^-1
    std::printf("sparse points, %.0f deg: %.3f cm / %.4f deg from the truth\n", angle, err.translation.norm() * 100,
                err.AngleRad() * 180 / M_PI);
    EXPECT_LT(err.translation.norm(), 0.01) << angle;
    EXPECT_LT(err.AngleRad() * 180 / M_PI, 0.5) << angle;
  }
}

// The 3DTK corridor (three real tilting-SICK scans, uos format with .pose odometry) through all six
// stages with a job that names only the folder: the bearing-angle features give no fit there, so
// align_pairs registers each pair from the scans' odometry. Against slam6d's .frames (its own ICP
// result: a reference, not ground truth). The 2 cm / 0.5 degrees is not reached, neither by
// the library on the raw scans (benchmarks/accuracy/results/2026-12-18-laser-registration.md); the
// bound is near what the stages reach (results: 2026-12-18-laser17b-stages.md).
TEST(LaserPipeline, Slam6dExampleScansAgainstFrames) {
  RECON_REQUIRE_DATASET(dir, "3dtk_slam6d_example_scans");
  testing::TempDir d;
  const std::string job = d / "job.yaml";
  testing::WriteText(
      job,
      "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: corridor, source: uos, path: " + dir + "}\n");
  const std::string s = RunSixStages(job);
  const Manifest m = ReadManifest(s + "/40_pairwise");
  EXPECT_EQ(m.counts.at("pairs"), 2);
  EXPECT_EQ(m.counts.at("pairs_failed"), 0);
  const std::vector<StampedPose> ref = ReadTumTrajectory(s + "/10_frames/reference.tum");
  ASSERT_EQ(ref.size(), 3u);
  const Errors eo = Compare(ReadTumTrajectory(s + "/10_frames/sensor_odometry.tum"), ref);
  const Errors ef = Compare(ReadTumTrajectory(s + "/50_refined/trajectory.tum"), ref);
  Print("3DTK corridor, the scans' odometry vs .frames", eo);
  Print("3DTK corridor, refined vs .frames", ef);
  // .frames is slam6d's ICP, not ground truth, and scan002's line is its first iteration only (the next
  // test); on this corridor the axis and the pitch are weakly held, and slam6d's own ICP moves 2-8 cm when
  // its points are thinned (results/2026-12-18-laser-pipeline.md, "3DTK against slam6d"). The bound is
  // what the default keeps, not the 2 cm / 0.5 deg.
  EXPECT_LE(ef.max_step_cm, 5.5);
  EXPECT_LE(ef.max_step_deg, 2.2);
  EXPECT_LE(ef.max_position_cm, 7.0);
}

// The same scans with slam6d's own settings (config/jobs/slam6d_3dtk.yaml: point-to-point ICP within
// 25 cm, 50 iterations, every return, odometry start, metascan). slam6d converged scan001, so .frames
// holds its end pose: that step is held to the 2 cm / 0.5 deg. Scan002 hit slam6d's 50
// iterations and .frames kept only its first-iteration pose (slam6d writes the end pose when it
// converges), which no converged registration reproduces: that step is bounded near what the settings reach.
TEST(LaserPipeline, Slam6dSettingsReproduceTheStepSlam6dConverged) {
  RECON_REQUIRE_DATASET(dir, "3dtk_slam6d_example_scans");
  testing::TempDir d;
  std::string text = testing::ReadText(std::string(RECON_SOURCE_DIR) + "/config/jobs/slam6d_3dtk.yaml");
  for (const auto& [from, to] :
       {std::pair<std::string, std::string>{"../../../shared/data/3dtk_slam6d_example_scans", dir},
        {"../../workspace/slam6d_3dtk", "ws"}}) {
    const size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
  }
  const std::string job = d / "job.yaml";
  testing::WriteText(job, text);
  const std::string s = RunSixStages(job);
  const std::vector<StampedPose> ref = ReadTumTrajectory(s + "/10_frames/reference.tum");
  const std::vector<StampedPose> fin = ReadTumTrajectory(s + "/50_refined/trajectory.tum");
  ASSERT_EQ(ref.size(), 3u);
  ASSERT_EQ(fin.size(), 3u);
  for (int k = 1; k < 3; ++k) {
    const Errors e = Compare({fin[k - 1], fin[k]}, {ref[k - 1], ref[k]});
    std::printf("3DTK slam6d settings vs .frames, step %d->%d: %.3f cm / %.4f deg\n", k - 1, k, e.max_step_cm,
                e.max_step_deg);
    EXPECT_LE(e.max_step_cm, k == 1 ? 2.0 : 3.5);
    EXPECT_LE(e.max_step_deg, k == 1 ? 0.5 : 1.2);
  }
}

}  // namespace
}  // namespace recon
