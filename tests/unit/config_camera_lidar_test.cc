// Job keys of camera_lidar sessions (issue 19): extrinsics.camera_from_lidar and calibration_file.
#include <gtest/gtest.h>

#include <filesystem>

#include "pipeline/config/job.h"
#include "pipeline/core/error.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

const std::vector<std::string> kStages = {"extract_frames"};

std::string Job(const std::string& session_keys) {
  return "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - name: rig\n    source: camera_lidar\n    path: "
         "rig\n" +
         session_keys + "stages: {}\n";
}

TEST(CameraLidarJob, ReadsExtrinsicsAndCalibrationFile) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "rig");
  const JobSpec job = LoadJobFromString(
      Job("    camera: {fx: 500, fy: 500, cx: 320, cy: 240, width: 640, height: 480}\n"
          "    extrinsics: {camera_from_lidar: [0, -1, 0, 0.1, 0, 0, -1, -0.2, 1, 0, 0, 0.05, 0, 0, 0, 1]}\n"
          "    calibration_file: rig/calib.txt\n"),
      dir / "job.yaml", {}, kStages);
  ASSERT_EQ(job.sessions.size(), 1u);
  const SessionSpec& s = job.sessions[0];
  EXPECT_EQ(s.source, SourceType::kCameraLidar);
  ASSERT_EQ(s.camera_from_lidar.size(), 16u);
  EXPECT_EQ(s.camera_from_lidar[3], 0.1);
  EXPECT_EQ(s.camera_from_lidar[8], 1.0);
  EXPECT_EQ(s.calibration_file, dir / "rig/calib.txt");
}

void ExpectKeyError(const std::string& keys, const std::string& key) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "rig");
  try {
    LoadJobFromString(Job(keys), dir / "job.yaml", {}, kStages);
    ADD_FAILURE() << "no error for " << keys;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
  }
}

TEST(CameraLidarJob, BadKeysNameTheKey) {
  const std::string cam = "    camera: {fx: 500, fy: 500, cx: 320, cy: 240, width: 640, height: 480}\n";
  ExpectKeyError(cam, "sessions.rig.extrinsics");  // no initial guess at all
  ExpectKeyError(cam + "    extrinsics: {camera_from_lidar: [1, 0, 0]}\n", "sessions.rig.extrinsics.camera_from_lidar");
  ExpectKeyError(cam + "    extrinsics: {camera_from_lidar: [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}\n",
                 "sessions.rig.extrinsics.camera_from_lidar");
  ExpectKeyError("    extrinsics: {camera_from_lidar: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}\n",
                 "sessions.rig.camera");  // neither a camera block nor a calibration file
}

TEST(CameraLidarJob, OtherSourcesRefuseTheKeys) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "tum");
  try {
    LoadJobFromString(
        "schema_version: 1\njob: {workspace: ws}\nsessions:\n  - {name: t, source: tum, path: tum, "
        "calibration_file: x.txt}\nstages: {}\n",
        dir / "job.yaml", {}, kStages);
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "sessions.t.calibration_file");
  }
}

}  // namespace
}  // namespace recon
