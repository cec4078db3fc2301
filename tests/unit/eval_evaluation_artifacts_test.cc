// WriteEvaluationArtifacts and ReadListedReference: the reference evaluation files of a stage.
#include "pipeline/eval/evaluation_artifacts.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/manifest.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

const char* const kFiles[] = {"metrics.json", "metrics.txt", "trajectory_top.png", "ate_error.png"};

// A 40-pose loop (10 Hz) and an estimate in another world frame with a small error per pose.
std::vector<StampedPose> Reference() {
  std::vector<StampedPose> gt;
  for (int k = 0; k < 40; ++k) {
    const double a = 2 * M_PI * k / 40;
    Rigid3d p;
    p.translation = {2.0 * std::cos(a), 0.1 * std::sin(2 * a), std::sin(a)};
    gt.push_back({100.0 + 0.1 * k, p});
  }
  return gt;
}
std::vector<StampedPose> Estimate(const std::vector<StampedPose>& gt, double error_m) {
  Rigid3d world;
  world.translation = {0.5, -1.0, 2.0};
  std::vector<StampedPose> est;
  for (size_t k = 0; k < gt.size(); ++k) {
    StampedPose p = gt[k];
    p.world_from_cam = world * p.world_from_cam;
    p.world_from_cam.translation.x() += (k % 2 ? error_m : -error_m);
    est.push_back(p);
  }
  return est;
}

TEST(EvalEvaluationArtifacts, WritesTheFourFilesAndTheirDigests) {
  const testing::TempDir dir;
  const std::vector<StampedPose> gt = Reference();
  std::map<std::string, std::string> outputs{{"trajectory.tum", "x"}};
  const EvaluationOutcome out =
      WriteEvaluationArtifacts(dir.path(), gt, {{"odometry", "odometry", Estimate(gt, 0.01)}}, {}, &outputs);
  ASSERT_TRUE(out.evaluated);
  EXPECT_TRUE(out.failure.empty());
  ASSERT_EQ(out.evaluations.size(), 1u);
  EXPECT_NEAR(out.evaluations[0].ate.trans_m.rmse, 0.01, 1e-3);
  EXPECT_EQ(outputs.size(), 5u);
  EXPECT_EQ(outputs["trajectory.tum"], "x");  // other outputs are left alone
  for (const char* f : kFiles) {
    ASSERT_TRUE(FileExists(dir / f)) << f;
    EXPECT_EQ(outputs[f], Sha256File(dir / f)) << f;
  }
  // One trajectory: the evaluation's own JSON object and table.
  EXPECT_EQ(testing::ReadText(dir / "metrics.json"), TrajectoryEvaluationToJson(out.evaluations[0]) + "\n");
  EXPECT_EQ(testing::ReadText(dir / "metrics.txt"), TrajectoryEvaluationToText(out.evaluations[0]));
}

TEST(EvalEvaluationArtifacts, SeveralTrajectoriesAreKeyedAndHeaded) {
  const testing::TempDir dir;
  const std::vector<StampedPose> gt = Reference();
  std::map<std::string, std::string> outputs;
  const EvaluationOutcome out = WriteEvaluationArtifacts(
      dir.path(), gt, {{"first", "First one", Estimate(gt, 0.02)}, {"second", "Second", Estimate(gt, 0.005)}}, {},
      &outputs);
  ASSERT_TRUE(out.evaluated);
  ASSERT_EQ(out.evaluations.size(), 2u);
  EXPECT_EQ(testing::ReadText(dir / "metrics.json"),
            "{\"first\": " + TrajectoryEvaluationToJson(out.evaluations[0]) +
                ",\n \"second\": " + TrajectoryEvaluationToJson(out.evaluations[1]) + "}\n");
  EXPECT_EQ(testing::ReadText(dir / "metrics.txt"),
            "== First one ==\n" + TrajectoryEvaluationToText(out.evaluations[0]) + "\n== Second ==\n" +
                TrajectoryEvaluationToText(out.evaluations[1]));
  EXPECT_NEAR(out.evaluations[1].ate.trans_m.rmse, 0.005, 1e-3);  // the plots show the last one
  EXPECT_EQ(outputs.size(), 4u);
}

TEST(EvalEvaluationArtifacts, NoReferenceWritesNothing) {
  const testing::TempDir dir;
  std::map<std::string, std::string> outputs;
  const EvaluationOutcome out =
      WriteEvaluationArtifacts(dir.path(), std::nullopt, {{"odometry", "odometry", Reference()}}, {}, &outputs);
  EXPECT_FALSE(out.evaluated);
  EXPECT_TRUE(out.failure.empty());
  EXPECT_TRUE(outputs.empty());
  for (const char* f : kFiles) EXPECT_FALSE(FileExists(dir / f)) << f;
}

TEST(EvalEvaluationArtifacts, TooFewAssociatedPosesGiveTheReasonAndNoFiles) {
  const testing::TempDir dir;
  std::vector<StampedPose> gt = Reference();
  std::vector<StampedPose> est = Estimate(gt, 0.0);
  for (StampedPose& p : est) p.timestamp_s += 50.0;  // nothing within max_dt_s
  std::map<std::string, std::string> outputs;
  const EvaluationOutcome out = WriteEvaluationArtifacts(dir.path(), gt, {{"odometry", "odometry", est}}, {}, &outputs);
  EXPECT_FALSE(out.evaluated);
  EXPECT_FALSE(out.failure.empty());
  EXPECT_TRUE(outputs.empty());
  for (const char* f : kFiles) EXPECT_FALSE(FileExists(dir / f)) << f;
}

TEST(EvalEvaluationArtifacts, ReferenceOnlyWhenTheFramesManifestListsIt) {
  const testing::TempDir dir;
  const std::vector<StampedPose> gt = Reference();
  const std::string text = FormatTumTrajectory(gt);
  WriteFileAtomic(dir / "reference.tum", text);
  Manifest m;
  m.stage = "extract_frames";
  WriteManifest(dir.path(), &m);
  EXPECT_FALSE(ReadListedReference(dir.path()));  // a file left by an older run is not current
  m.outputs["reference.tum"] = Sha256Hex(text);
  WriteManifest(dir.path(), &m);
  const std::optional<std::vector<StampedPose>> ref = ReadListedReference(dir.path());
  ASSERT_TRUE(ref);
  EXPECT_EQ(ref->size(), gt.size());
  const testing::TempDir empty;
  EXPECT_THROW(ReadListedReference(empty.path()), InputError);  // no manifest at all
}

}  // namespace
}  // namespace recon
