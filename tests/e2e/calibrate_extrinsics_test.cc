// calibrate_extrinsics through `recon run`: a synthetic camera_lidar folder (images/ PNG + clouds/
// organised ASCII PCD from pipeline/calib/synthetic_rig, exact truth) with a perturbed initial extrinsic
// in the job -> 05_calibration/extrinsics.yaml near the truth; the later stages are skipped for the rig;
// sessions that are not rigs skip the stage unless the job names it (then a ConfigError).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pipeline/calib/extrinsic_calibration.h"
#include "pipeline/calib/synthetic_rig.h"
#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// Organised ASCII PCD (x y z, NaN = no return): what ReadLaserScan reads back with width x height.
std::string PcdText(const LaserScan& s) {
  std::ostringstream o;
  o << "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " << s.width << "\nHEIGHT " << s.height
    << "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << s.size() << "\nDATA ascii\n";
  o.precision(9);
  for (size_t i = 0; i < s.size(); ++i) {
    if (s.valid[i])
      o << s.points[i].x() << ' ' << s.points[i].y() << ' ' << s.points[i].z() << '\n';
    else
      o << "nan nan nan\n";
  }
  return o.str();
}

std::string Flow16(const Eigen::Matrix4d& T) {
  std::ostringstream o;
  o.precision(17);
  o << '[';
  for (int i = 0; i < 16; ++i) o << (i ? ", " : "") << T(i / 4, i % 4);
  return o.str() + ']';
}

Eigen::Matrix4d ReadMatrix(const YAML::Node& n) {
  Eigen::Matrix4d T;
  EXPECT_EQ(n.size(), 16u);
  for (int i = 0; i < 16; ++i) T(i / 4, i % 4) = n[i].as<double>();
  return T;
}

TEST(CalibrateExtrinsicsStage, SyntheticRigThroughRecon) {
  testing::TempDir d;
  const SyntheticRigOptions rig = VgaSyntheticRig(0.01);
  const Eigen::Matrix4d truth = SyntheticRigTruth();
  const Eigen::Matrix4d start = PerturbExtrinsic(truth, 3, -3, 3, 0.05, -0.05, 0.03);
  const int kFrames = 6;
  MakeDirs(d / "rig/images");
  MakeDirs(d / "rig/clouds");
  for (int i = 0; i < kFrames; ++i) {
    const SyntheticRigFrame f = RenderSyntheticRigFrame(rig, truth, i);
    const std::string stem = "00000" + std::to_string(i);
    ASSERT_TRUE(cv::imwrite(d / ("rig/images/" + stem + ".png"), f.grey));
    testing::WriteText(d / ("rig/clouds/" + stem + ".pcd"), PcdText(f.scan));
  }
  const std::string job = d / "job.yaml";
  testing::WriteText(job,
                     "schema_version: 1\njob: {workspace: ws, threads: 2}\nsessions:\n  - name: rig\n"
                     "    source: camera_lidar\n    path: rig\n"
                     "    camera: {fx: 500, fy: 500, cx: 319.5, cy: 239.5, width: 640, height: 480}\n"
                     "    extrinsics: {camera_from_lidar: " +
                         Flow16(start) + "}\nstages: {calibrate_extrinsics: {method: edges}}\n");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job, &out), 0) << out;
  EXPECT_NE(out.find("extract_frames"), std::string::npos) << out;  // the later stages: skipped, saying so
  EXPECT_NE(out.find("skipped"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(d / "ws/rig/10_frames")) << out;
  const std::string dir = d / "ws/rig/05_calibration";
  ASSERT_TRUE(FileExists(dir + "/manifest.yaml")) << out;
  const YAML::Node y = YAML::LoadFile(dir + "/extrinsics.yaml");
  const Eigen::Matrix4d est = ReadMatrix(y["camera_from_lidar"]);
  const Eigen::Matrix4d init = ReadMatrix(y["initial_camera_from_lidar"]);
  EXPECT_LT(RotationErrorDeg(init, start), 1e-9);
  const double rot = RotationErrorDeg(est, truth), trans = TranslationErrorM(est, truth);
  std::printf("synthetic rig, %d frames, start %.3f deg %.4f m off: estimate %.4f deg, %.5f m off the truth\n", kFrames,
              RotationErrorDeg(start, truth), TranslationErrorM(start, truth), rot, trans);
  EXPECT_LT(rot, 0.1);
  EXPECT_LT(trans, 0.005);
  for (int i = 0; i < kFrames; ++i) {
    const std::string stem = "00000" + std::to_string(i);
    EXPECT_TRUE(FileExists(dir + "/projection_" + stem + ".jpg")) << stem;
  }
  // Same inputs: up to date, and the artifact unchanged.
  const std::string before = ReadFileToString(dir + "/extrinsics.yaml");
  ASSERT_EQ(testing::RunRecon("run " + job, &out), 0) << out;
  EXPECT_NE(out.find("up to date"), std::string::npos) << out;
  EXPECT_EQ(ReadFileToString(dir + "/extrinsics.yaml"), before);
}

TEST(CalibrateExtrinsicsStage, OtherSessionsSkipUnlessNamed) {
  testing::TempDir d;
  MakeDirs(d / "seq");
  const std::string session =
      "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: t, source: tum, path: seq}\n";
  testing::WriteText(d / "plain.yaml", session);
  std::string out;
  EXPECT_EQ(testing::RunRecon("run " + d / "plain.yaml" + " --only calibrate_extrinsics", &out), 0) << out;
  EXPECT_NE(out.find("not a camera_lidar session"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(d / "ws/t/05_calibration"));
  testing::WriteText(d / "named.yaml", session + "stages: {calibrate_extrinsics: {method: paper}}\n");
  EXPECT_EQ(testing::RunRecon("run " + d / "named.yaml" + " --only calibrate_extrinsics", &out), 2) << out;
  EXPECT_NE(out.find("sessions.t.source"), std::string::npos) << out;
}

}  // namespace
}  // namespace recon
