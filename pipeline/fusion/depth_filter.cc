#include "pipeline/fusion/depth_filter.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "pipeline/core/error.h"

namespace recon {
namespace {
std::string Str(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
}  // namespace

void DepthFilterOptions::Check(const std::string& p) const {
  if (!(min_depth_m >= 0.0)) throw ConfigError("must be >= 0, got " + Str(min_depth_m), p + "min_depth_m");
  if (!(max_depth_m > min_depth_m))
    throw ConfigError("must be > min_depth_m (" + Str(min_depth_m) + "), got " + Str(max_depth_m), p + "max_depth_m");
  if (!(edge_jump_ratio >= 0.0))
    throw ConfigError("must be >= 0 (0 = off), got " + Str(edge_jump_ratio), p + "edge_jump_ratio");
  if (edge_radius_px < 1 || edge_radius_px > 5)
    throw ConfigError("must be in [1, 5], got " + std::to_string(edge_radius_px), p + "edge_radius_px");
}

void DepthNoiseModel::Check(const std::string& p) const {
  if (!(sigma_base_m > 0.0)) throw ConfigError("must be > 0, got " + Str(sigma_base_m), p + "sigma_base_m");
  if (!(sigma_quadratic_per_m >= 0.0))
    throw ConfigError("must be >= 0, got " + Str(sigma_quadratic_per_m), p + "sigma_quadratic_per_m");
  if (!(z_ref_m >= 0.0)) throw ConfigError("must be >= 0, got " + Str(z_ref_m), p + "z_ref_m");
}

void CheckFusionFrame(const cv::Mat& color_bgr, const cv::Mat& depth_m, const Intrinsics& k) {
  if (depth_m.type() != CV_32FC1) throw InputError("fusion input", "depth must be CV_32FC1 metres");
  if (color_bgr.type() != CV_8UC3) throw InputError("fusion input", "colour must be CV_8UC3 BGR");
  if (depth_m.cols != k.width || depth_m.rows != k.height || color_bgr.size() != depth_m.size())
    throw InputError("fusion input", "image sizes (colour " + std::to_string(color_bgr.cols) + "x" +
                                         std::to_string(color_bgr.rows) + ", depth " + std::to_string(depth_m.cols) +
                                         "x" + std::to_string(depth_m.rows) + ") differ from the intrinsics " +
                                         std::to_string(k.width) + "x" + std::to_string(k.height));
  if (!(k.fx > 0 && k.fy > 0)) throw InputError("fusion input", "intrinsics fx, fy must be > 0");
}

cv::Mat FilterDepth(const cv::Mat& depth_m, const DepthFilterOptions& o, DepthFilterStats* stats) {
  RECON_CHECK(depth_m.type() == CV_32FC1);
  const int rows = depth_m.rows, cols = depth_m.cols;
  const float zmin = static_cast<float>(o.min_depth_m), zmax = static_cast<float>(o.max_depth_m);
  // In-range depth (0 elsewhere) first, so the edge test only sees usable neighbours.
  cv::Mat in_range(rows, cols, CV_32FC1);
  cv::Mat out(rows, cols, CV_32FC1);
  std::vector<size_t> valid(rows, 0), range(rows, 0), edge(rows, 0);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < rows; ++v) {
    const float* src = depth_m.ptr<float>(v);
    float* dst = in_range.ptr<float>(v);
    for (int u = 0; u < cols; ++u) {
      const float z = src[u];
      if (!(z > 0.0f)) {  // also rejects NaN
        dst[u] = 0.0f;
        continue;
      }
      ++valid[v];
      if (z < zmin || z > zmax || !std::isfinite(z)) {
        dst[u] = 0.0f;
        ++range[v];
      } else {
        dst[u] = z;
      }
    }
  }
  const int r = o.edge_radius_px;
  const float ratio = static_cast<float>(o.edge_jump_ratio);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < rows; ++v) {
    const float* src = in_range.ptr<float>(v);
    float* dst = out.ptr<float>(v);
    const int v0 = std::max(0, v - r), v1 = std::min(rows - 1, v + r);
    for (int u = 0; u < cols; ++u) {
      const float z = src[u];
      dst[u] = z;
      if (z == 0.0f || ratio == 0.0f) continue;
      const float limit = ratio * z;
      const int u0 = std::max(0, u - r), u1 = std::min(cols - 1, u + r);
      bool jump = false;
      for (int vv = v0; vv <= v1; ++vv) {
        const float* nrow = in_range.ptr<float>(vv);
        for (int uu = u0; uu <= u1; ++uu) {
          const float zn = nrow[uu];
          jump |= (zn != 0.0f) & (std::fabs(zn - z) > limit);
        }
      }
      if (jump) {
        dst[u] = 0.0f;
        ++edge[v];
      }
    }
  }
  if (stats) {
    *stats = DepthFilterStats{};
    for (int v = 0; v < rows; ++v) {
      stats->valid_in += valid[v];
      stats->dropped_range += range[v];
      stats->dropped_edge += edge[v];
    }
  }
  return out;
}

}  // namespace recon
