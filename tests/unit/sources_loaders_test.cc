// Frame sources: TUM association against a hand-made example, and every shared real layout
// (TUM, 7-Scenes, Open3D) with the right counts, intrinsics and reference poses.
#include <gtest/gtest.h>

#include "pipeline/core/error.h"
#include "pipeline/sources/frame_source.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

TEST(Association, HandMadeExample) {
  // rgb:   1.00 1.03 1.07 1.10 1.50
  // depth: 1.01 1.02 1.08 1.30
  // |dt| <= 0.02: candidates (1.00,1.01)=.01 (1.00,1.02)=.02 (1.03,1.02)=.01 (1.03,1.01)=.02
  //               (1.07,1.08)=.01 (1.10,1.08)=.02. Greedy by |dt|: (1.00,1.01), (1.03,1.02),
  // (1.07,1.08); 1.10 loses 1.08; 1.50 and 1.30 have no partner.
  const std::vector<double> rgb = {1.00, 1.03, 1.07, 1.10, 1.50}, depth = {1.01, 1.02, 1.08, 1.30};
  const auto m = AssociateTimestamps(rgb, depth, 0.02 + 1e-9);
  const std::vector<std::pair<size_t, size_t>> want = {{0, 0}, {1, 1}, {2, 2}};
  EXPECT_EQ(m, want);
}

TEST(TumFolder, ListsWithoutAssociationsFileAndAttachesGroundTruth) {
  testing::TempDir d;
  testing::WriteText(d / "rgb.txt",
                     "# color images\n10.000 rgb/10.000.png\n10.033 rgb/10.033.png\n10.100 rgb/10.100.png\n");
  testing::WriteText(d / "depth.txt",
                     "# depth\n10.005 depth/10.005.png\n10.040 depth/10.040.png\n10.300 depth/10.300.png\n");
  testing::WriteText(d / "groundtruth.txt",
                     "# timestamp tx ty tz qx qy qz qw\n10.001 1 2 3 0 0 0 1\n10.034 4 5 6 0 0 0.7071068 0.7071068\n");
  const SessionSource s = OpenTumFolder(d.path());
  ASSERT_EQ(s.frames.size(), 2u);
  EXPECT_EQ(s.frames[0].color_path, d / "rgb/10.000.png");
  EXPECT_EQ(s.frames[0].depth_path, d / "depth/10.005.png");
  EXPECT_EQ(s.frames[1].timestamp_ns, 10033000000LL);
  EXPECT_TRUE(s.has_ground_truth);
  EXPECT_NEAR(s.frames[1].world_from_cam->translation.x(), 4, 1e-12);
  EXPECT_NEAR(s.frames[1].world_from_cam->AngleRad(), M_PI / 2, 1e-6);
  EXPECT_FALSE(s.intrinsics.has_value());
}

TEST(TumFolder, MalformedListNamesFileAndLine) {
  testing::TempDir d;
  testing::WriteText(d / "rgb.txt", "10.0 a.png\nbroken\n");
  testing::WriteText(d / "depth.txt", "10.0 b.png\n");
  try {
    OpenTumFolder(d.path());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), d / "rgb.txt");
    EXPECT_NE(e.reason().find("line 2"), std::string::npos);
  }
  EXPECT_THROW(OpenTumFolder(d / "missing"), InputError);
}

TEST(TumIntrinsics, FromFolderName) {
  EXPECT_DOUBLE_EQ(TumIntrinsicsFromFolderName("/x/rgbd_dataset_freiburg1_desk")->fx, 517.3);
  EXPECT_DOUBLE_EQ(TumIntrinsicsFromFolderName("/x/tum_fr3_cabinet/")->fx, 535.4);
  EXPECT_FALSE(TumIntrinsicsFromFolderName("/x/tum_fr3_cabinet")->HasDistortion());
  EXPECT_TRUE(TumIntrinsicsFromFolderName("/x/tum_fr1_rpy")->HasDistortion());
  EXPECT_FALSE(TumIntrinsicsFromFolderName("/x/my_room").has_value());
}

TEST(SharedData, TumDesk9) {
  RECON_REQUIRE_DATASET(dir, "tum_fr1_desk_9frames");
  const SessionSource s = OpenTumFolder(dir);
  EXPECT_EQ(s.frames.size(), 9u);
  EXPECT_TRUE(s.has_ground_truth);
  EXPECT_EQ(s.depth_scale, 5000);
  const cv::Mat depth = LoadDepthMetres(s.frames[0].depth_path, s.depth_scale);
  EXPECT_EQ(depth.type(), CV_32FC1);
  EXPECT_EQ(depth.cols, 640);
  cv::Mat valid = depth > 0;
  std::vector<float> z;
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u)
      if (depth.at<float>(v, u) > 0) z.push_back(depth.at<float>(v, u));
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  EXPECT_NEAR(z[z.size() / 2], 1.1, 0.15);  // README: median valid depth 1.08-1.19 m
}

TEST(SharedData, TumRpy184AndCabinet58) {
  RECON_REQUIRE_DATASET(rpy, "tum_fr1_rpy_450_649");
  RECON_REQUIRE_DATASET(cab, "tum_fr3_cabinet_58keyframes");
  const SessionSource a = OpenTumFolder(rpy);
  EXPECT_EQ(a.frames.size(), 184u);
  EXPECT_TRUE(a.has_ground_truth);
  const SessionSource b = OpenTumFolder(cab);
  EXPECT_EQ(b.frames.size(), 58u);
  EXPECT_TRUE(b.has_ground_truth);
  EXPECT_FALSE(LoadColor(b.frames[0].color_path).empty());  // JPEG colour
}

TEST(SharedData, SevenScenes250) {
  RECON_REQUIRE_DATASET(dir, "sevenscenes_redkitchen_first250");
  const SessionSource s = OpenSevenScenesFolder(dir);
  EXPECT_EQ(s.frames.size(), 250u);
  EXPECT_TRUE(s.has_ground_truth);
  ASSERT_TRUE(s.intrinsics.has_value());
  EXPECT_DOUBLE_EQ(s.intrinsics->fx, 585.0);
  EXPECT_DOUBLE_EQ(s.intrinsics->cx, 320.0);
  EXPECT_EQ(s.depth_scale, 1000);
  const Eigen::Matrix3d R = s.frames[10].world_from_cam->R();
  EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  // Same poses as the TUM-style groundtruth.txt written beside them.
  const SessionSource t = OpenTumFolder(dir);
  ASSERT_EQ(t.frames.size(), 250u);
  EXPECT_LT((t.frames[100].world_from_cam->translation - s.frames[100].world_from_cam->translation).norm(), 1e-4);
}

TEST(SharedData, Open3d5) {
  RECON_REQUIRE_DATASET(dir, "open3d_testdata_rgbd");
  const SessionSource s = OpenOpen3dFolder(dir);
  EXPECT_EQ(s.frames.size(), 5u);
  ASSERT_TRUE(s.intrinsics.has_value());
  EXPECT_DOUBLE_EQ(s.intrinsics->fx, 525.0);
  EXPECT_DOUBLE_EQ(s.intrinsics->cy, 239.5);
  EXPECT_EQ(s.intrinsics->width, 640);
  EXPECT_TRUE(s.has_ground_truth);
  // README: the camera moves about 0.1 m over the 5 frames.
  const double moved = (s.frames[4].world_from_cam->translation - s.frames[0].world_from_cam->translation).norm();
  EXPECT_GT(moved, 0.02);
  EXPECT_LT(moved, 0.3);
}

TEST(Images, MissingAndCorrupt) {
  testing::TempDir d;
  EXPECT_THROW(LoadColor(d / "none.png"), InputError);
  testing::WriteText(d / "bad.png", "garbage");
  try {
    LoadDepthMetres(d / "bad.png", 5000);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.reason().find("cannot decode"), std::string::npos);
  }
}

}  // namespace
}  // namespace recon
