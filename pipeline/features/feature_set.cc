#include "pipeline/features/feature_set.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/error.h"

namespace recon {

const char* ToString(DescriptorKind kind) {
  switch (kind) {
    case DescriptorKind::kFloat32: return "float32";
    case DescriptorKind::kBinary: return "binary";
  }
  return "unknown";
}

namespace {

struct Offset {
  int dx, dy, d2;
};

// Window offsets sorted nearest first with a fixed tie order, so the result never depends on
// scan details.
std::vector<Offset> SortedOffsets(int r) {
  std::vector<Offset> offs;
  offs.reserve(static_cast<size_t>((2 * r + 1) * (2 * r + 1)));
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx) offs.push_back({dx, dy, dx * dx + dy * dy});
  std::sort(offs.begin(), offs.end(), [](const Offset& a, const Offset& b) {
    if (a.d2 != b.d2) return a.d2 < b.d2;
    if (a.dy != b.dy) return a.dy < b.dy;
    return a.dx < b.dx;
  });
  return offs;
}

}  // namespace

void AttachDepth(const cv::Mat& depth_m, const Intrinsics& intrinsics, int window_radius_px, FeatureSet* features) {
  RECON_CHECK(features != nullptr);
  if (window_radius_px < 0)
    throw ConfigError("depth window radius must be >= 0, got " + std::to_string(window_radius_px),
                      "depth_window_radius_px");
  if (!depth_m.empty() && depth_m.type() != CV_32FC1)
    throw InputError("depth_m", "expected a CV_32FC1 depth image in metres, got OpenCV type " +
                                    std::to_string(depth_m.type()));
  const size_t n = features->keypoints.size();
  features->depth_m.assign(n, 0.f);
  features->points_cam.assign(n, Eigen::Vector3f::Zero());
  if (depth_m.empty()) return;
  const std::vector<Offset> offs = SortedOffsets(window_radius_px);
  for (size_t i = 0; i < n; ++i) {
    const Keypoint& kp = features->keypoints[i];
    if (!std::isfinite(kp.x) || !std::isfinite(kp.y)) continue;
    const int u0 = static_cast<int>(std::lround(kp.x));
    const int v0 = static_cast<int>(std::lround(kp.y));
    for (const Offset& o : offs) {
      const int u = u0 + o.dx, v = v0 + o.dy;
      if (u < 0 || v < 0 || u >= depth_m.cols || v >= depth_m.rows) continue;
      const float z = depth_m.at<float>(v, u);
      if (std::isfinite(z) && z > 0.f) {
        features->depth_m[i] = z;
        features->points_cam[i] = intrinsics.Backproject(kp.x, kp.y, z).cast<float>();
        break;
      }
    }
  }
}

}  // namespace recon
