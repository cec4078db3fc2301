// Laser scan readers: the uos unit/handedness conversion (round trip, points and poses consistent,
// slam6d's Euler convention), KITTI .bin, text, PCD and PLY on hand-made files, and the shared 3DTK,
// KITTI and PJLab scans against the counts their READMEs state.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>

#include "pipeline/core/error.h"
#include "pipeline/sources/frame_source.h"
#include "pipeline/sources/laser_scan.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

TEST(UosScan, ConvertsCentimetresLeftHandedToMetresCameraAxes) {
  testing::TempDir d;
  // Right, up, forward in the uos frame (cm), and a no-return reading.
  testing::WriteText(d / "scan000.3d", "2 x 1\n100 0 0\n0 100 0\n0 0 100\n0 3276.5 0\n");
  const LaserScan s = ReadUosScan(d / "scan000.3d");
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s.line_length, 2);
  EXPECT_TRUE(s.points[0].isApprox(Eigen::Vector3f(1, 0, 0)));   // right stays +x
  EXPECT_TRUE(s.points[1].isApprox(Eigen::Vector3f(0, -1, 0)));  // up is -y (y down)
  EXPECT_TRUE(s.points[2].isApprox(Eigen::Vector3f(0, 0, 1)));   // forward stays +z
  EXPECT_EQ(s.valid, (std::vector<uint8_t>{1, 1, 1, 0}));
  // The map from uos coordinates to ours has determinant < 0: it changes the handedness.
  Eigen::Matrix3f m;
  m << s.points[0], s.points[1], s.points[2];
  EXPECT_LT(m.determinant(), 0.f);
}

TEST(UosScan, RoundTripKeepsPointsAndValidity) {
  LaserScan s;
  s.line_length = 3;
  const std::vector<Eigen::Vector3f> pts = {{0.5f, -0.25f, 2.f}, {1.234f, 0.5f, 3.5f}, {-2.f, 1.f, 0.75f},
                                            {0.f, 0.f, 0.f},     {4.f, -3.f, 12.f},    {0.1f, 0.2f, 0.3f}};
  for (size_t i = 0; i < pts.size(); ++i) {
    s.points.push_back(pts[i]);
    s.valid.push_back(i == 3 ? 0 : 1);
  }
  s.width = 6;
  testing::TempDir d;
  WriteUosScan(d / "a.3d", s);
  const LaserScan r = ReadLaserScan(d / "a.3d");
  ASSERT_EQ(r.size(), s.size());
  EXPECT_EQ(r.line_length, 3);
  EXPECT_EQ(r.valid, s.valid);
  for (size_t i = 0; i < s.size(); ++i)
    if (s.valid[i]) EXPECT_LT((r.points[i] - s.points[i]).norm(), 1e-5f) << i;
  // The file is in cm with y up: the first point's line reads "50 25 200".
  const std::string text = testing::ReadText(d / "a.3d");
  EXPECT_NE(text.find("\n50 25 200\n"), std::string::npos) << text;
}

TEST(UosPoses, SimilarityKeepsPointsAndPosesConsistent) {
  // A slam6d transform M (uos frame, cm) maps a scan point into the world: p_w = M p_s. Converting
  // the point and the pose separately must give the same converted world point.
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();
  m.topRightCorner<3, 1>() = Eigen::Vector3d(12, -40, 157);
  const Eigen::Vector3d p_s_cm(30, 80, 250);
  const Eigen::Vector3d p_w_cm = (m * p_s_cm.homogeneous()).head<3>();
  const Eigen::Vector3d ours_s(0.3, -0.8, 2.5), ours_w(0.01 * p_w_cm.x(), -0.01 * p_w_cm.y(), 0.01 * p_w_cm.z());
  const Rigid3d t = UosMatrixToRigid(m);
  EXPECT_LT((t.R() * ours_s + t.translation - ours_w).norm(), 1e-12);
  EXPECT_NEAR(t.R().determinant(), 1.0, 1e-12);
}

TEST(UosPoses, PoseFileFollowsSlam6dEulerToMatrix4) {
  testing::TempDir d;
  testing::WriteText(d / "s.pose", "10 -20 30\n30 40 50\n");
  const double x = 30 * M_PI / 180, y = 40 * M_PI / 180, z = 50 * M_PI / 180;
  const double sx = std::sin(x), cx = std::cos(x), sy = std::sin(y), cy = std::cos(y), sz = std::sin(z),
               cz = std::cos(z);
  // slam6d globals.icc EulerToMatrix4, column-major alignxf[0..10].
  const double a[12] = {cy * cz,
                        sx * sy * cz + cx * sz,
                        -cx * sy * cz + sx * sz,
                        0,
                        -cy * sz,
                        -sx * sy * sz + cx * cz,
                        cx * sy * sz + sx * cz,
                        0,
                        sy,
                        -sx * cy,
                        cx * cy,
                        0};
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 12; ++i) m(i % 4, i / 4) = a[i];
  m.topRightCorner<3, 1>() = Eigen::Vector3d(10, -20, 30);
  const Rigid3d want = UosMatrixToRigid(m), got = ReadUosPoseFile(d / "s.pose");
  EXPECT_LT((want.R() - got.R()).norm(), 1e-12);
  EXPECT_LT((want.translation - got.translation).norm(), 1e-12);
  EXPECT_LT((got.translation - Eigen::Vector3d(0.1, 0.2, 0.3)).norm(), 1e-12);
}

TEST(UosPoses, FramesFileTakesTheLastLineColumnMajor) {
  testing::TempDir d;
  testing::WriteText(d / "s.frames",
                     "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 2\n"
                     "0 1 0 0 -1 0 0 0 0 0 1 0 100 200 300 1 1\n");
  const Rigid3d t = ReadUosFramesFile(d / "s.frames");
  // Column 0 is (0, 1, 0): uos x -> uos y; in ours x -> -y. Translation (1, -2, 3) m.
  EXPECT_LT((t.R() * Eigen::Vector3d::UnitX() - Eigen::Vector3d(0, -1, 0)).norm(), 1e-12);
  EXPECT_LT((t.translation - Eigen::Vector3d(1, -2, 3)).norm(), 1e-12);
  testing::WriteText(d / "bad.frames", "1 2 3\n");
  EXPECT_THROW(ReadUosFramesFile(d / "bad.frames"), InputError);
}

TEST(UosFolder, SharedScansCountsAndPoses) {
  RECON_REQUIRE_DATASET(root, "3dtk_slam6d_example_scans");
  const SessionSource s = OpenSession("uos_scans", root);
  ASSERT_EQ(s.frames.size(), 3u);
  EXPECT_TRUE(s.laser);
  EXPECT_TRUE(s.has_ground_truth);
  const size_t no_returns[3] = {1481, 1313, 1618};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(s.frames[i].timestamp_ns, i * 1000000000LL);
    const LaserScan scan = LoadScan(s, s.frames[i]);
    ASSERT_EQ(scan.size(), 81360u);
    EXPECT_EQ(scan.line_length, 360);
    EXPECT_EQ(scan.size() / scan.line_length, 226u);
    EXPECT_EQ(scan.size() - scan.CountValid(), no_returns[i]) << i;
  }
  // First scan is the world; scan 1 is ~1.57 m and scan 2 ~3.38 m forward (+z), odometry likewise.
  EXPECT_NEAR(s.frames[0].world_from_cam->AngleRad(), 0, 1e-12);
  EXPECT_NEAR(s.frames[1].world_from_cam->translation.z(), 1.568, 0.01);
  EXPECT_NEAR(s.frames[2].world_from_cam->translation.z(), 3.378, 0.01);
  EXPECT_NEAR(s.frames[2].odometry_world_from_cam->translation.z(), 3.380, 0.01);
  // uos y -9.1 cm (down in its y-up frame) is +0.091 m in ours (y down).
  EXPECT_NEAR(s.frames[1].world_from_cam->translation.y(), 0.0908, 0.001);
  // Odometry and slam6d's result agree to a few cm and a fraction of a degree.
  for (int i = 1; i < 3; ++i) {
    const Rigid3d d = s.frames[i].odometry_world_from_cam->Inverse() * *s.frames[i].world_from_cam;
    EXPECT_LT(d.translation.norm(), 0.05) << i;
    EXPECT_LT(d.AngleRad(), 1.0 * M_PI / 180) << i;
  }
}

TEST(KittiBin, SmallFileAndSharedSweep) {
  testing::TempDir d;
  const float v[8] = {1.f, 2.f, 3.f, 0.5f, -4.f, 5.f, -6.f, 0.25f};
  {
    std::ofstream f(d / "000000.bin", std::ios::binary);
    f.write(reinterpret_cast<const char*>(v), sizeof(v));
  }
  const LaserScan s = ReadLaserScan(d / "000000.bin");
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.points[1], Eigen::Vector3f(-4, 5, -6));
  EXPECT_EQ(s.intensity, (std::vector<float>{0.5f, 0.25f}));
  {
    std::ofstream f(d / "bad.bin", std::ios::binary);
    f.write(reinterpret_cast<const char*>(v), 12);
  }
  EXPECT_THROW(ReadLaserScan(d / "bad.bin"), InputError);

  RECON_REQUIRE_DATASET(root, "kitti_object_velodyne_camera");
  const LaserScan k = ReadLaserScan(root + "/velodyne/000000.bin");
  EXPECT_EQ(k.size(), 115384u);
  EXPECT_EQ(k.CountValid(), k.size());
  Eigen::Vector3f lo = k.points[0], hi = k.points[0];
  for (const auto& p : k.points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  EXPECT_NEAR(lo.x(), -71.0, 0.1);
  EXPECT_NEAR(hi.x(), 73.0, 0.1);
  EXPECT_NEAR(lo.z(), -5.16, 0.01);
  EXPECT_NEAR(hi.z(), 2.67, 0.01);
}

TEST(TextScan, XyzWithAndWithoutIntensity) {
  testing::TempDir d;
  testing::WriteText(d / "a.xyz", "# header\n1 2 3 10\n4 5 6 20\n");
  testing::WriteText(d / "b.txt", "1 2 3\n4 5 6\nnan 0 0\n");
  const LaserScan a = ReadLaserScan(d / "a.xyz"), b = ReadLaserScan(d / "b.txt");
  EXPECT_EQ(a.intensity, (std::vector<float>{10, 20}));
  EXPECT_TRUE(b.intensity.empty());
  EXPECT_EQ(b.valid, (std::vector<uint8_t>{1, 1, 0}));
  testing::WriteText(d / "c.txt", "1 2\n");
  EXPECT_THROW(ReadLaserScan(d / "c.txt"), InputError);
}

TEST(PclScan, OrganisedPcdWithRingAndIntensityAndAsciiPly) {
  testing::TempDir d;
  testing::WriteText(d / "o.pcd",
                     "VERSION 0.7\nFIELDS x y z intensity ring\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n"
                     "WIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n"
                     "1 0 0 5 0\n0 1 0 6 0\nnan nan nan 7 1\n0 0 2 8 1\n");
  const LaserScan o = ReadLaserScan(d / "o.pcd");
  ASSERT_EQ(o.size(), 4u);
  EXPECT_EQ(o.width, 2);
  EXPECT_EQ(o.height, 2);
  EXPECT_EQ(o.ring, (std::vector<int>{0, 0, 1, 1}));
  EXPECT_EQ(o.intensity, (std::vector<float>{5, 6, 7, 8}));
  EXPECT_EQ(o.valid, (std::vector<uint8_t>{1, 1, 0, 1}));
  EXPECT_EQ(o.points[3], Eigen::Vector3f(0, 0, 2));
  testing::WriteText(d / "p.ply",
                     "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                     "end_header\n1 2 3\n4 5 6\n7 8 9\n");
  const LaserScan p = ReadLaserScan(d / "p.ply");
  ASSERT_EQ(p.size(), 3u);
  EXPECT_EQ(p.height, 1);
  EXPECT_EQ(p.points[2], Eigen::Vector3f(7, 8, 9));
  EXPECT_TRUE(p.ring.empty());
  testing::WriteText(d / "broken.pcd", "not a pcd\n");
  EXPECT_THROW(ReadLaserScan(d / "broken.pcd"), InputError);
}

// Regression (laser_scan_fuzz): PCL's PCDReader SEGVs on a valid header after other bytes; such a
// file is refused by our header check first, naming the file.
TEST(PclScan, HeaderNotAtTheStartIsRefusedBeforePcl) {
  testing::TempDir d;
  const std::string input =
      testing::ReadText(std::string(RECON_SOURCE_DIR) + "/fuzz/regressions/laser_scan_fuzz/pcd_after_junk");
  testing::WriteText(d / "junk.pcd", input.substr(1));  // the fuzz target's first byte picks the format
  try {
    ReadLaserScan(d / "junk.pcd");
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("junk.pcd"), std::string::npos) << e.what();
  }
}

// Regression (laser_scan_fuzz): PCL's PLYReader aborts on a list property of the vertex element.
TEST(PclScan, PlyListPropertyOutsideFacesIsRefusedBeforePcl) {
  testing::TempDir d;
  const std::string input =
      testing::ReadText(std::string(RECON_SOURCE_DIR) + "/fuzz/regressions/laser_scan_fuzz/ply_vertex_list_property");
  testing::WriteText(d / "v.ply", input.substr(1));
  EXPECT_THROW(ReadLaserScan(d / "v.ply"), InputError);
}

TEST(PclScan, SharedCompressedPcdHasRingsAndIntensity) {
  RECON_REQUIRE_DATASET(root, "pjlab_lidar_camera_calib");
  const LaserScan s = ReadLaserScan(root + "/1/calib.pcd");
  ASSERT_EQ(s.size(), 101340u);
  ASSERT_EQ(s.ring.size(), s.size());
  ASSERT_EQ(s.intensity.size(), s.size());
  EXPECT_EQ(*std::min_element(s.ring.begin(), s.ring.end()), 0);
  EXPECT_EQ(*std::max_element(s.ring.begin(), s.ring.end()), 63);
  EXPECT_EQ(*std::min_element(s.intensity.begin(), s.intensity.end()), 1.f);
  EXPECT_EQ(*std::max_element(s.intensity.begin(), s.intensity.end()), 254.f);
  EXPECT_EQ(s.CountValid(), s.size());
}

TEST(LaserFolders, CloudsAndPointsInFileNameOrder) {
  testing::TempDir d;
  testing::WriteText(d / "b.xyz", "1 1 1\n");
  testing::WriteText(d / "a.txt", "2 2 2\n");
  testing::WriteText(d / "notes.md", "ignored\n");
  const SessionSource c = OpenSession("clouds", d.path());
  ASSERT_EQ(c.frames.size(), 2u);
  EXPECT_EQ(c.frames[0].scan_path, d / "a.txt");
  EXPECT_EQ(c.frames[1].timestamp_ns, 1000000000LL);
  EXPECT_FALSE(c.has_ground_truth);
  EXPECT_EQ(LoadScan(c, c.frames[1]).points[0], Eigen::Vector3f(1, 1, 1));
  const SessionSource p = OpenSession("points", d.path());
  EXPECT_EQ(p.frames.size(), 2u);
  EXPECT_EQ(p.type, "points");
  testing::TempDir empty;
  EXPECT_THROW(OpenCloudFolder(empty.path()), InputError);
  EXPECT_THROW(OpenUosFolder(empty / "missing"), InputError);
}

}  // namespace
}  // namespace recon
