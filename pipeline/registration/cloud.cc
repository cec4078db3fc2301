#include "pipeline/registration/cloud.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <tuple>

#include "pipeline/core/error.h"

namespace recon {

void DepthCloudOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& rule, double v) {
    throw ConfigError(rule + ", got " + std::to_string(v), "cloud." + field);
  };
  if (pixel_stride < 1) fail("pixel_stride", "must be >= 1", pixel_stride);
  if (!(voxel_size_m >= 0) || !std::isfinite(voxel_size_m))
    fail("voxel_size_m", "must be >= 0 (m; 0 = off)", voxel_size_m);
  if (!(min_depth_m >= 0)) fail("min_depth_m", "must be >= 0 (m)", min_depth_m);
  if (!(max_depth_m > min_depth_m)) fail("max_depth_m", "must be > min_depth_m (m)", max_depth_m);
  if (normal_radius_px < 1) fail("normal_radius_px", "must be >= 1", normal_radius_px);
  if (!(normal_max_depth_jump > 0))
    fail("normal_max_depth_jump", "must be > 0 (fraction of depth)", normal_max_depth_jump);
  if (normal_min_neighbors < 3) fail("normal_min_neighbors", "must be >= 3", normal_min_neighbors);
}

RegistrationCloud CloudFromDepth(const cv::Mat& depth_m, const Intrinsics& K, const DepthCloudOptions& o) {
  o.Check();
  if (depth_m.empty() || depth_m.type() != CV_32FC1)
    throw InputError("depth image", "expected a non-empty CV_32FC1 image in metres");
  if (depth_m.cols != K.width || depth_m.rows != K.height)
    throw InputError("depth image", "size " + std::to_string(depth_m.cols) + "x" + std::to_string(depth_m.rows) +
                                        " differs from the intrinsics' " + std::to_string(K.width) + "x" +
                                        std::to_string(K.height));
  const int W = depth_m.cols, H = depth_m.rows, r = o.normal_radius_px;
  auto valid = [&](float z) { return std::isfinite(z) && z > o.min_depth_m && z < o.max_depth_m; };
  RegistrationCloud cloud;
  cloud.points.reserve(size_t(W / o.pixel_stride + 1) * size_t(H / o.pixel_stride + 1));
  if (o.compute_normals) cloud.normals.reserve(cloud.points.capacity());
  // Window pixels are sub-sampled for large radii: the PCA needs the shape, not every pixel.
  const int step = std::max(1, r / 3);
  for (int v = 0; v < H; v += o.pixel_stride) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < W; u += o.pixel_stride) {
      const float z = row[u];
      if (!valid(z)) continue;
      const Eigen::Vector3d p = K.Backproject(u, v, z);
      if (!o.compute_normals) {
        cloud.points.push_back(p);
        continue;
      }
      const double jump = o.normal_max_depth_jump * z;
      int count = 0;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d sum_sq = Eigen::Matrix3d::Zero();
      for (int dv = -r; dv <= r; dv += step) {
        const int vv = v + dv;
        if (vv < 0 || vv >= H) continue;
        const float* nrow = depth_m.ptr<float>(vv);
        for (int du = -r; du <= r; du += step) {
          const int uu = u + du;
          if (uu < 0 || uu >= W) continue;
          const float zz = nrow[uu];
          if (!valid(zz) || std::abs(zz - z) > jump) continue;
          const Eigen::Vector3d q = K.Backproject(uu, vv, zz) - p;  // centred on p for conditioning
          sum += q;
          sum_sq += q * q.transpose();
          ++count;
        }
      }
      if (count < o.normal_min_neighbors) continue;
      const Eigen::Vector3d mean = sum / count;
      const Eigen::Matrix3d cov = sum_sq / count - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(cov);
      // A line-like window (rank 1) has no normal.
      if (!(es.eigenvalues()(1) > 1e-3 * es.eigenvalues()(2))) continue;
      Eigen::Vector3d n = es.eigenvectors().col(0).normalized();
      if (n.dot(p) > 0) n = -n;  // towards the camera (at the origin)
      cloud.points.push_back(p);
      cloud.normals.push_back(n);
    }
  }
  if (o.voxel_size_m > 0) return VoxelDownsample(cloud, o.voxel_size_m);
  return cloud;
}

RegistrationCloud WithRadiusNormals(const RegistrationCloud& cloud, double radius_m, int min_neighbours) {
  RECON_CHECK(radius_m > 0 && min_neighbours >= 3);
  const double inv = 1.0 / radius_m, r2 = radius_m * radius_m;
  auto cell = [&](const Eigen::Vector3d& p) {
    return std::array<int64_t, 3>{int64_t(std::floor(p.x() * inv)), int64_t(std::floor(p.y() * inv)),
                                  int64_t(std::floor(p.z() * inv))};
  };
  // Points sorted by cell (then index): each cell is a contiguous range.
  std::vector<std::pair<std::array<int64_t, 3>, uint32_t>> keyed(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) keyed[i] = {cell(cloud.points[i]), uint32_t(i)};
  std::sort(keyed.begin(), keyed.end());
  auto range_of = [&](const std::array<int64_t, 3>& c) {
    const auto lo = std::lower_bound(keyed.begin(), keyed.end(), std::make_pair(c, uint32_t(0)));
    auto hi = lo;
    while (hi != keyed.end() && hi->first == c) ++hi;
    return std::make_pair(lo, hi);
  };
  RegistrationCloud out;
  std::vector<uint32_t> nb;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d& p = cloud.points[i];
    const std::array<int64_t, 3> c = cell(p);
    nb.clear();
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto [lo, hi] = range_of({c[0] + dx, c[1] + dy, c[2] + dz});
          for (auto it = lo; it != hi; ++it)
            if ((cloud.points[it->second] - p).squaredNorm() <= r2) nb.push_back(it->second);
        }
    if (int(nb.size()) < min_neighbours) continue;
    std::sort(nb.begin(), nb.end());
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (uint32_t k : nb) mean += cloud.points[k];
    mean /= double(nb.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (uint32_t k : nb) cov += (cloud.points[k] - mean) * (cloud.points[k] - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    Eigen::Vector3d n = es.eigenvectors().col(0).normalized();
    if (n.dot(p) > 0) n = -n;  // towards the origin
    out.points.push_back(p);
    out.normals.push_back(n);
  }
  return out;
}

RegistrationCloud VoxelDownsample(const RegistrationCloud& cloud, double voxel_size_m) {
  RECON_CHECK(voxel_size_m > 0);
  const bool with_normals = cloud.has_normals();
  struct Item {
    int64_t x, y, z;
    size_t index;
  };
  std::vector<Item> items;
  items.reserve(cloud.size());
  const double inv = 1.0 / voxel_size_m;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d& p = cloud.points[i];
    items.push_back(
        {int64_t(std::floor(p.x() * inv)), int64_t(std::floor(p.y() * inv)), int64_t(std::floor(p.z() * inv)), i});
  }
  std::sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    return std::tie(a.x, a.y, a.z, a.index) < std::tie(b.x, b.y, b.z, b.index);
  });
  RegistrationCloud out;
  for (size_t s = 0; s < items.size();) {
    size_t e = s;
    Eigen::Vector3d ps = Eigen::Vector3d::Zero(), ns = Eigen::Vector3d::Zero();
    while (e < items.size() && items[e].x == items[s].x && items[e].y == items[s].y && items[e].z == items[s].z) {
      ps += cloud.points[items[e].index];
      if (with_normals) ns += cloud.normals[items[e].index];
      ++e;
    }
    const double cnt = double(e - s);
    if (with_normals) {
      if (ns.norm() > 1e-6 * cnt) {  // opposite normals in one voxel (thin object): no usable normal
        out.points.push_back(ps / cnt);
        out.normals.push_back(ns.normalized());
      }
    } else {
      out.points.push_back(ps / cnt);
    }
    s = e;
  }
  return out;
}

RegistrationCloud TransformCloud(const RegistrationCloud& cloud_in_b, const Rigid3d& a_from_b) {
  RegistrationCloud out;
  const Eigen::Matrix3d R = a_from_b.R();
  out.points.reserve(cloud_in_b.size());
  for (const auto& p : cloud_in_b.points) out.points.push_back(R * p + a_from_b.translation);
  if (cloud_in_b.has_normals()) {
    out.normals.reserve(cloud_in_b.size());
    for (const auto& n : cloud_in_b.normals) out.normals.push_back(R * n);
  }
  return out;
}

RegistrationCloud MergeClouds(const std::vector<RegistrationCloud>& clouds) {
  RegistrationCloud out;
  bool all_normals = !clouds.empty();
  size_t total = 0;
  for (const auto& c : clouds) {
    total += c.size();
    if (!c.has_normals() && c.size() > 0) all_normals = false;
  }
  out.points.reserve(total);
  for (const auto& c : clouds) out.points.insert(out.points.end(), c.points.begin(), c.points.end());
  if (all_normals) {
    out.normals.reserve(total);
    for (const auto& c : clouds) out.normals.insert(out.normals.end(), c.normals.begin(), c.normals.end());
  }
  return out;
}

}  // namespace recon
