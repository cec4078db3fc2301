// Preview pictures of a fused map: the camera view puts a point where the pinhole projects it
// (nearest wins, back faces culled); the top view keeps the highest point per pixel, clips above
// the cameras and draws the camera path in red.
#include <gtest/gtest.h>

#include "pipeline/eval/preview.h"

namespace recon {
namespace {

Intrinsics SmallCamera() {
  Intrinsics K;
  K.width = 64, K.height = 48, K.fx = K.fy = 50, K.cx = 31.5, K.cy = 23.5;
  return K;
}

TEST(EvalPreview, CameraViewProjectsNearestPointAndCullsBackFaces) {
  PointCloud c;
  c.points = {{0, 0, 1}, {0, 0, 2}, {0.5f, 0, 1}};
  c.normals = {{0, 0, -1}, {0, 0, -1}, {0, 0, 1}};  // the third faces away from the camera
  c.colors_rgb = {{{255, 0, 0}}, {{0, 255, 0}}, {{0, 0, 255}}};
  const cv::Mat img = RenderCamera(c, SmallCamera(), Rigid3d(), 0.01);
  ASSERT_EQ(img.type(), CV_8UC3);
  ASSERT_EQ(img.cols, 64);
  // (0, 0, 1) projects to (31.5, 23.5) -> pixel (32, 24) after rounding; red (BGR 0, 0, 255) in front.
  EXPECT_EQ(img.at<cv::Vec3b>(24, 32), cv::Vec3b(0, 0, 255));
  // The culled point would be at u = 50 * 0.5 + 31.5 = 56.5.
  EXPECT_EQ(img.at<cv::Vec3b>(24, 57), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(img.at<cv::Vec3b>(24, 56), cv::Vec3b(0, 0, 0));
}

TEST(EvalPreview, TopViewKeepsTheHighestPointAndClipsAboveTheCameras) {
  // Cameras held upright at height 1.5 (world z up; camera y = world -z), moving along world x.
  Rigid3d a, b;
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // camera x = world x, camera y = world -z, camera z = world y
  a.rotation = Eigen::Quaterniond(R), a.translation = {0, 0, 1.5};
  b.rotation = Eigen::Quaterniond(R), b.translation = {1, 0, 1.5};
  PointCloud c;
  c.points = {{0.5f, 1, 0}, {0.5f, 1, 1}, {0.5f, 1, 2.5f}};  // floor, table, above the clip height
  c.colors_rgb = {{{0, 0, 255}}, {{0, 255, 0}}, {{255, 255, 255}}};
  const cv::Mat img = RenderTop(c, {a, b}, 0.01, 256, 0.5);
  ASSERT_FALSE(img.empty());
  int green = 0, blue = 0, white = 0, red = 0;
  for (int v = 0; v < img.rows; ++v)
    for (int u = 0; u < img.cols; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      green += p == cv::Vec3b(0, 255, 0);
      blue += p == cv::Vec3b(255, 0, 0);
      white += p == cv::Vec3b(255, 255, 255);
      red += p == cv::Vec3b(0, 0, 255);
    }
  EXPECT_EQ(green, 1);  // the table hides the floor below it
  EXPECT_EQ(blue, 0);
  EXPECT_EQ(white, 0);  // 2.5 m is above 1.5 + 0.5
  EXPECT_GT(red, 10);   // the camera path
}

TEST(EvalPreview, ScaleBarIsARoundLengthAboutAFifthOfTheWidth) {
  cv::Mat img(100, 400, CV_8UC3, cv::Scalar(0, 0, 0));
  DrawScaleBar(img, 0.01);  // 400 px of 1 cm: a fifth is 0.8 m, the bar 0.5 m = 50 px
  int white = 0;
  for (int x = 0; x < img.cols; ++x) white += img.at<cv::Vec3b>(img.rows - 10, x) == cv::Vec3b(255, 255, 255);
  EXPECT_EQ(white, 51);  // both ends drawn
  cv::Mat tiny(20, 40, CV_8UC3, cv::Scalar(0, 0, 0));
  DrawScaleBar(tiny, 0.01);
  EXPECT_EQ(cv::countNonZero(tiny.reshape(1)), 0) << "too small for a bar: left as it is";
}

}  // namespace
}  // namespace recon
