// Rig calibration files: the KITTI projection chain and the PJLab calib.txt reader on the shared
// files, and bad files giving InputError naming the file and the line.
#include "pipeline/calib/calibration_file.h"

#include <gtest/gtest.h>

#include "pipeline/core/error.h"
#include "pipeline/sources/laser_scan.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

int CountInImage(const LaserScan& scan, const Eigen::Matrix4d& T, const Intrinsics& K, int w, int h) {
  int n = 0;
  for (const auto& pf : scan.points) {
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * pf.cast<double>() + T.topRightCorner<3, 1>();
    if (q.z() <= 0) continue;
    const Eigen::Vector2d uv = K.Project(q);
    if (uv.x() >= 0 && uv.y() >= 0 && uv.x() < w && uv.y() < h) ++n;
  }
  return n;
}

TEST(RigCalibrationFile, KittiChainMatchesP2R0Tr) {
  RECON_REQUIRE_DATASET(dir, "kitti_object_velodyne_camera");
  for (const char* stem : {"000000", "000001"}) {
    const std::string path = dir + "/calib/" + stem + ".txt";
    const RigCalibration c = ReadRigCalibrationFile(path);
    EXPECT_EQ(c.format, "kitti");
    EXPECT_FALSE(c.camera.HasDistortion());
    const Eigen::Matrix<double, 3, 4> P = ReadKittiVeloToImage2(path);
    Eigen::Matrix3d K;
    K << c.camera.fx, 0, c.camera.cx, 0, c.camera.fy, c.camera.cy, 0, 0, 1;
    const Eigen::Matrix<double, 3, 4> P2 = K * c.camera_from_lidar.topRows<3>();
    EXPECT_LT((P2 - P).norm() / P.norm(), 1e-9) << stem;
    const Eigen::Matrix3d R = c.camera_from_lidar.topLeftCorner<3, 3>();
    EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-5);
  }
  // README: 20 285 points of 000000 project into its 1224 x 370 image.
  const RigCalibration c = ReadRigCalibrationFile(dir + "/calib/000000.txt");
  const LaserScan scan = ReadLaserScan(dir + "/velodyne/000000.bin");
  EXPECT_EQ(CountInImage(scan, c.camera_from_lidar, c.camera, 1224, 370), 20285);
  EXPECT_NEAR(c.camera.fx, 707.0493, 1e-4);
}

TEST(RigCalibrationFile, PjlabCalibTxt) {
  RECON_REQUIRE_DATASET(dir, "pjlab_lidar_camera_calib");
  const RigCalibration c = ReadRigCalibrationFile(dir + "/1/calib.txt");
  EXPECT_EQ(c.format, "pjlab");
  EXPECT_NEAR(c.camera.fx, 2152.8, 0.1);
  EXPECT_NEAR(c.camera.cy, 605.9, 0.1);
  EXPECT_NEAR(c.camera.distortion[0], -0.1192, 1e-4);
  EXPECT_NEAR(c.camera.distortion[3], 0.0014, 1e-6);
  EXPECT_EQ(c.camera.distortion[4], 0.0);
  // README: the camera centre is at (0.099, -0.030, -0.394) m in the LiDAR frame, LiDAR x -> camera z.
  const Eigen::Matrix3d R = c.camera_from_lidar.topLeftCorner<3, 3>();
  const Eigen::Vector3d C = -R.transpose() * c.camera_from_lidar.topRightCorner<3, 1>();
  EXPECT_NEAR(C.x(), 0.099, 0.001);
  EXPECT_NEAR(C.y(), -0.030, 0.001);
  EXPECT_NEAR(C.z(), -0.394, 0.001);
  EXPECT_GT(R(2, 0), 0.99);
  // README: 12 437 points of 1/ project into the 1920 x 1200 image with T.
  const LaserScan scan = ReadLaserScan(dir + "/1/calib.pcd");
  EXPECT_NEAR(CountInImage(scan, c.camera_from_lidar, c.camera, 1920, 1200), 12437, 25);
}

void ExpectInputError(const std::string& text, const std::string& needle) {
  testing::TempDir tmp;
  const std::string path = tmp / "calib.txt";
  testing::WriteText(path, text);
  try {
    ReadRigCalibrationFile(path);
    ADD_FAILURE() << "no error for: " << text;
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(RigCalibrationFile, BadFilesNameFileAndLine) {
  const std::string K = "K: 500 0 320 0 500 240 0 0 1\n";
  const std::string T = "T: 1 0 0 0 0 1 0 0 0 0 1 0\n";
  ExpectInputError(K + "D: 0 0 0\n" + T, "line 2");                          // wrong count
  ExpectInputError(K + "D: 0 0 0 0\nT: 1 0 0 0 0 1 0 0 0 0 1\n", "line 3");  // 11 numbers
  ExpectInputError(K + "T: 1 0 0 0 0 1 0 0 0 0 1 x\n", "line 2");            // not a number
  ExpectInputError(K + "T: 2 0 0 0 0 1 0 0 0 0 1 0\n", "line 2");            // not rigid
  ExpectInputError(K + "\nno colon here\n", "line 3");
  ExpectInputError(K, "missing key 'T'");
  ExpectInputError("P2: 700 0 600 0 0 700 180 0 0 0 1 0\nR0_rect: 1 0 0 0 1 0 0 0 1\n", "Tr_velo_to_cam");
  ExpectInputError("foo: 1 2 3\n", "neither");
  try {
    ReadRigCalibrationFile("/nonexistent/calib.txt");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "/nonexistent/calib.txt");
  }
}

}  // namespace
}  // namespace recon
