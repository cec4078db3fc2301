// camera_lidar folders: images/<stem> and clouds/<stem> paired by stem, unpaired files named.
#include "pipeline/sources/camera_lidar.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "pipeline/core/error.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

void Touch(const std::string& p) { testing::WriteText(p, "x"); }

TEST(CameraLidarFolder, PairsByStemSorted) {
  testing::TempDir tmp;
  std::filesystem::create_directories(tmp / "images");
  std::filesystem::create_directories(tmp / "clouds");
  Touch(tmp / "images/b.jpg");
  Touch(tmp / "images/a.png");
  Touch(tmp / "clouds/a.pcd");
  Touch(tmp / "clouds/b.bin");
  Touch(tmp / "clouds/notes.md");  // not a cloud: ignored
  const auto f = ListCameraLidarFolder(tmp.path());
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].stem, "a");
  EXPECT_EQ(f[0].image_path, tmp / "images/a.png");
  EXPECT_EQ(f[0].cloud_path, tmp / "clouds/a.pcd");
  EXPECT_EQ(f[1].cloud_path, tmp / "clouds/b.bin");
}

TEST(CameraLidarFolder, UnpairedAndMissingAreInputErrors) {
  testing::TempDir tmp;
  EXPECT_THROW(ListCameraLidarFolder(tmp.path()), InputError);
  std::filesystem::create_directories(tmp / "images");
  std::filesystem::create_directories(tmp / "clouds");
  EXPECT_THROW(ListCameraLidarFolder(tmp.path()), InputError);  // no pair
  Touch(tmp / "images/a.png");
  Touch(tmp / "clouds/a.pcd");
  Touch(tmp / "clouds/c.pcd");
  try {
    ListCameraLidarFolder(tmp.path());
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), tmp / "clouds/c.pcd");
  }
}

}  // namespace
}  // namespace recon
