#include "pipeline/features/feature_set.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/error.h"

namespace recon {

const char* ToString(DescriptorKind kind) {
  switch (kind) {
    case DescriptorKind::kFloat32:
      return "float32";
    case DescriptorKind::kBinary:
      return "binary";
  }
  return "unknown";
}

DepthWindowLookup::DepthWindowLookup(int window_radius_px) {
  if (window_radius_px < 0)
    throw ConfigError("depth window radius must be >= 0, got " + std::to_string(window_radius_px),
                      "depth_window_radius_px");
  // Sorted nearest first with a fixed tie order, so the result never depends on scan details.
  const int r = window_radius_px;
  offsets_.reserve(static_cast<size_t>((2 * r + 1) * (2 * r + 1)));
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx) offsets_.push_back({dx, dy, dx * dx + dy * dy});
  std::sort(offsets_.begin(), offsets_.end(), [](const Offset& a, const Offset& b) {
    if (a.d2 != b.d2) return a.d2 < b.d2;
    if (a.dy != b.dy) return a.dy < b.dy;
    return a.dx < b.dx;
  });
}

float DepthWindowLookup::operator()(const cv::Mat& depth_m, double x, double y) const {
  int u = 0, v = 0;
  return Find(depth_m, x, y, &u, &v) ? depth_m.at<float>(v, u) : 0.f;
}

bool DepthWindowLookup::Find(const cv::Mat& depth_m, double x, double y, int* u_out, int* v_out) const {
  if (depth_m.empty() || !std::isfinite(x) || !std::isfinite(y)) return false;
  if (std::abs(x) > 1e6 || std::abs(y) > 1e6) return false;
  const int u0 = static_cast<int>(std::lround(x));
  const int v0 = static_cast<int>(std::lround(y));
  for (const Offset& o : offsets_) {
    const int u = u0 + o.dx, v = v0 + o.dy;
    if (u < 0 || v < 0 || u >= depth_m.cols || v >= depth_m.rows) continue;
    const float z = depth_m.at<float>(v, u);
    if (std::isfinite(z) && z > 0.f) {
      *u_out = u, *v_out = v;
      return true;
    }
  }
  return false;
}

void AttachDepth(const cv::Mat& depth_m, const Intrinsics& intrinsics, int window_radius_px, FeatureSet* features) {
  RECON_CHECK(features != nullptr);
  const DepthWindowLookup lookup(window_radius_px);
  if (!depth_m.empty() && depth_m.type() != CV_32FC1)
    throw InputError("depth_m",
                     "expected a CV_32FC1 depth image in metres, got OpenCV type " + std::to_string(depth_m.type()));
  const size_t n = features->keypoints.size();
  features->depth_m.assign(n, 0.f);
  features->points_cam.assign(n, Eigen::Vector3f::Zero());
  if (depth_m.empty()) return;
  for (size_t i = 0; i < n; ++i) {
    const Keypoint& kp = features->keypoints[i];
    const float z = lookup(depth_m, kp.x, kp.y);
    if (z > 0.f) {
      features->depth_m[i] = z;
      features->points_cam[i] = intrinsics.Backproject(kp.x, kp.y, z).cast<float>();
    }
  }
}

void AttachLaserPoints(const cv::Mat& range_m, const cv::Mat& points, int window_radius_px, FeatureSet* features) {
  RECON_CHECK(features != nullptr);
  const DepthWindowLookup lookup(window_radius_px);
  if (range_m.type() != CV_32FC1 || points.type() != CV_32FC3 || range_m.size() != points.size())
    throw InputError("laser points", "expected a CV_32FC1 range image and CV_32FC3 points of the same size");
  const size_t n = features->keypoints.size();
  features->depth_m.assign(n, 0.f);
  features->points_cam.assign(n, Eigen::Vector3f::Zero());
  for (size_t i = 0; i < n; ++i) {
    int u = 0, v = 0;
    if (!lookup.Find(range_m, features->keypoints[i].x, features->keypoints[i].y, &u, &v)) continue;
    const cv::Vec3f& p = points.at<cv::Vec3f>(v, u);
    features->depth_m[i] = range_m.at<float>(v, u);
    features->points_cam[i] = Eigen::Vector3f(p[0], p[1], p[2]);
  }
}

}  // namespace recon
