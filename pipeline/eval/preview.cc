#include "pipeline/eval/preview.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgproc.hpp>

namespace recon {
namespace {

cv::Vec3b Bgr(const std::array<uint8_t, 3>& rgb) { return cv::Vec3b(rgb[2], rgb[1], rgb[0]); }

}  // namespace

// Orthographic view from above: "up" is minus the mean camera y axis (cameras are held upright,
// whatever the world frame is); image right is the first camera's x axis in the ground plane.
cv::Mat RenderTop(const PointCloud& cloud, const std::vector<Rigid3d>& cams, double voxel_m, int max_px, double clip_m,
                  double* metres_per_px) {
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const Rigid3d& c : cams) up -= c.R().col(1);
  up = up.norm() > 1e-6 ? up.normalized() : Eigen::Vector3d(-cams[0].R().col(1));
  Eigen::Vector3d right = cams[0].R().col(0);
  right -= right.dot(up) * up;
  if (right.norm() < 1e-6) right = up.unitOrthogonal();
  right.normalize();
  const Eigen::Vector3d down = (-up).cross(right);
  double top = -std::numeric_limits<double>::infinity();
  for (const Rigid3d& c : cams) top = std::max(top, c.translation.dot(up));
  const double max_h = top + clip_m;
  double a0 = 1e300, a1 = -1e300, b0 = 1e300, b1 = -1e300;
  for (const Rigid3d& c : cams) {
    const double a = c.translation.dot(right), b = c.translation.dot(down);
    a0 = std::min(a0, a), a1 = std::max(a1, a), b0 = std::min(b0, b), b1 = std::max(b1, b);
  }
  for (const auto& p : cloud.points) {
    const Eigen::Vector3d q = p.cast<double>();
    if (q.dot(up) > max_h) continue;
    const double a = q.dot(right), b = q.dot(down);
    a0 = std::min(a0, a), a1 = std::max(a1, a), b0 = std::min(b0, b), b1 = std::max(b1, b);
  }
  const double px = std::max(voxel_m, std::max(a1 - a0, b1 - b0) / (max_px - 1));
  if (metres_per_px) *metres_per_px = px;
  const int w = std::min(max_px, static_cast<int>((a1 - a0) / px) + 1);
  const int h = std::min(max_px, static_cast<int>((b1 - b0) / px) + 1);
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::Mat height(h, w, CV_32FC1, cv::Scalar(-std::numeric_limits<float>::infinity()));
  auto pixel = [&](const Eigen::Vector3d& q, int* u, int* v) {
    *u = std::clamp(static_cast<int>((q.dot(right) - a0) / px), 0, w - 1);
    *v = std::clamp(static_cast<int>((q.dot(down) - b0) / px), 0, h - 1);
  };
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d q = cloud.points[i].cast<double>();
    const double hh = q.dot(up);
    if (hh > max_h) continue;
    int u, v;
    pixel(q, &u, &v);
    if (hh > height.at<float>(v, u)) {
      height.at<float>(v, u) = static_cast<float>(hh);
      img.at<cv::Vec3b>(v, u) = cloud.colors_rgb.empty() ? cv::Vec3b(255, 255, 255) : Bgr(cloud.colors_rgb[i]);
    }
  }
  // The camera path on top, red.
  for (size_t i = 0; i < cams.size(); ++i) {
    int u, v;
    pixel(cams[i].translation, &u, &v);
    if (i > 0) {
      int u0, v0;
      pixel(cams[i - 1].translation, &u0, &v0);
      cv::line(img, {u0, v0}, {u, v}, cv::Scalar(0, 0, 255), 1, cv::LINE_8);
    }
    if (i == 0) cv::circle(img, {u, v}, 3, cv::Scalar(0, 0, 255), cv::FILLED, cv::LINE_8);
  }
  return img;
}

void DrawScaleBar(cv::Mat& img, double metres_per_px) {
  if (img.cols < 80 || img.rows < 30 || !(metres_per_px > 0)) return;
  const double want_m = 0.2 * img.cols * metres_per_px;
  const double p = std::pow(10.0, std::floor(std::log10(want_m)));
  const double m = want_m / p;
  const double bar_m = (m < 2 ? 1 : m < 5 ? 2 : 5) * p;
  const int len = static_cast<int>(std::lround(bar_m / metres_per_px));
  const int x0 = 8, y = img.rows - 10;
  cv::rectangle(img, {x0 - 1, y - 3}, {x0 + len + 1, y + 3}, cv::Scalar(0, 0, 0), cv::FILLED);
  cv::rectangle(img, {x0, y - 2}, {x0 + len, y + 2}, cv::Scalar(255, 255, 255), cv::FILLED);
  char label[32];
  std::snprintf(label, sizeof label, bar_m >= 1 ? "%.3g m" : "%.3g cm", bar_m >= 1 ? bar_m : bar_m * 100);
  cv::putText(img, label, {x0, y - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(img, label, {x0, y - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

// The map through a pinhole camera: each point a square splat about one voxel wide, nearest wins;
// points whose normal faces away from the camera are culled.
cv::Mat RenderCamera(const PointCloud& cloud, const Intrinsics& K, const Rigid3d& world_from_cam, double voxel_m) {
  cv::Mat img(K.height, K.width, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::Mat zbuf(K.height, K.width, CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  const Rigid3d cam_from_world = world_from_cam.Inverse();
  const Eigen::Vector3d centre = world_from_cam.translation;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d pw = cloud.points[i].cast<double>();
    if (!cloud.normals.empty()) {
      const Eigen::Vector3d n = cloud.normals[i].cast<double>();
      if (n.squaredNorm() > 0 && n.dot(pw - centre) > 0) continue;
    }
    const Eigen::Vector3d pc = cam_from_world * pw;
    if (pc.z() < 0.05) continue;
    const double u = K.fx * pc.x() / pc.z() + K.cx, v = K.fy * pc.y() / pc.z() + K.cy;
    const int r = std::min(8, static_cast<int>(0.5 * voxel_m * K.fx / pc.z() + 0.5));
    const int ui = static_cast<int>(std::lround(u)), vi = static_cast<int>(std::lround(v));
    if (ui + r < 0 || vi + r < 0 || ui - r >= K.width || vi - r >= K.height) continue;
    const float z = static_cast<float>(pc.z());
    const cv::Vec3b c = cloud.colors_rgb.empty() ? cv::Vec3b(255, 255, 255) : Bgr(cloud.colors_rgb[i]);
    for (int y = std::max(0, vi - r); y <= std::min(K.height - 1, vi + r); ++y)
      for (int x = std::max(0, ui - r); x <= std::min(K.width - 1, ui + r); ++x)
        if (z < zbuf.at<float>(y, x)) {
          zbuf.at<float>(y, x) = z;
          img.at<cv::Vec3b>(y, x) = c;
        }
  }
  return img;
}

}  // namespace recon
