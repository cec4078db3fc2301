// The laser frames extract_frames writes into 10_frames (ExtractLaserOne, laser.yaml), read back by
// the later stages of a laser session. Header only: the stages read them without linking
// extract_frames.
// laser/NNNNNN.points.f32: the sensor-frame point of every pixel of the range image (rows x cols =
// the index's nominal intrinsics height x width), raw float32 x y z, metres, (0, 0, 0) where the
// pixel has no return. Sensor frame: camera convention (x right, y down, z forward).
#pragma once

#include <fmt/format.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cstring>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/registration/cloud.h"

namespace recon {

// 10_frames/sensor_odometry.tum: the scans' own odometry (uos .pose), world = first scan; written
// only when the source has it.
inline constexpr const char* kSensorOdometryName = "sensor_odometry.tum";

inline std::string LaserPointsFile(frame_id_t id) { return fmt::format("laser/{:06}.points.f32", id); }

// CV_32FC3, rows x cols of the index. Throws InputError naming the file when it is missing or of
// the wrong size.
inline cv::Mat ReadLaserPoints(const std::string& frames_dir, const FrameIndex& index, const FrameEntry& e) {
  const std::string path = JoinPath(frames_dir, LaserPointsFile(e.id));
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  const int rows = index.intrinsics.height, cols = index.intrinsics.width;
  if (bytes.size() != static_cast<size_t>(rows) * cols * 12)
    throw InputError(path, fmt::format("{} bytes, expected {} x {} x 3 float32", bytes.size(), rows, cols));
  cv::Mat m(rows, cols, CV_32FC3);
  std::memcpy(m.data, bytes.data(), bytes.size());
  return m;
}

// The pixels with a return (non-zero point), row-major.
inline std::vector<Eigen::Vector3f> ValidLaserPoints(const cv::Mat& points) {
  std::vector<Eigen::Vector3f> out;
  for (int v = 0; v < points.rows; ++v)
    for (int u = 0; u < points.cols; ++u) {
      const cv::Vec3f& p = points.at<cv::Vec3f>(v, u);
      if (p[0] != 0.f || p[1] != 0.f || p[2] != 0.f) out.emplace_back(p[0], p[1], p[2]);
    }
  return out;
}

// The frame's returns as they are (sensor frame, m; no normals, no downsampling): for sparse
// feature-point images, whose points have too few image neighbours for the normals below.
inline RegistrationCloud ReadLaserReturns(const std::string& frames_dir, const FrameIndex& index, const FrameEntry& e) {
  RegistrationCloud c;
  for (const Eigen::Vector3f& p : ValidLaserPoints(ReadLaserPoints(frames_dir, index, e)))
    c.points.push_back(p.cast<double>());
  return c;
}

// The frame's returns as a registration cloud (sensor frame, m) with normals from the organised
// grid: PCA of the returns in the (2 r + 1)^2 pixel window (r = 2) within 5 % of the centre's
// range (at least 5 cm), oriented towards the sensor; pixels with fewer than 6 such neighbours are
// dropped. When voxel_size_m > 0, voxel-downsampled (registration/cloud.h VoxelDownsample), and when
// also normal_radius_m > 0 the normals estimated again on the voxels within that radius (registration/cloud.h
// WithRadiusNormals; a voxel with fewer than 6 there keeps its window normal).
// (ICP would otherwise estimate the normals with PCL's NormalEstimation, unordered and slower.)
inline RegistrationCloud ReadLaserCloud(const std::string& frames_dir, const FrameIndex& index, const FrameEntry& e,
                                        double voxel_size_m, double normal_radius_m = 0.0) {
  const cv::Mat pts = ReadLaserPoints(frames_dir, index, e);
  constexpr int kRadius = 2, kMinNeighbours = 6;
  auto at = [&](int v, int u) {
    const cv::Vec3f& p = pts.at<cv::Vec3f>(v, u);
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  RegistrationCloud c;
  for (int v = 0; v < pts.rows; ++v)
    for (int u = 0; u < pts.cols; ++u) {
      const Eigen::Vector3d p = at(v, u);
      if (p.isZero()) continue;
      const double gate = std::max(0.05, 0.05 * p.norm());
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      Eigen::Matrix3d sq = Eigen::Matrix3d::Zero();
      int n = 0;
      for (int dv = -kRadius; dv <= kRadius; ++dv)
        for (int du = -kRadius; du <= kRadius; ++du) {
          const int vv = v + dv, uu = u + du;
          if (vv < 0 || uu < 0 || vv >= pts.rows || uu >= pts.cols) continue;
          const Eigen::Vector3d q = at(vv, uu);
          if (q.isZero() || (q - p).norm() > gate) continue;
          mean += q;
          sq += q * q.transpose();
          ++n;
        }
      if (n < kMinNeighbours) continue;
      mean /= n;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(sq / n - mean * mean.transpose());
      Eigen::Vector3d normal = es.eigenvectors().col(0);
      if (normal.dot(p) > 0) normal = -normal;  // towards the sensor at the origin
      c.points.push_back(p);
      c.normals.push_back(normal.normalized());
    }
  if (voxel_size_m <= 0) return c;
  c = VoxelDownsample(c, voxel_size_m);
  if (normal_radius_m <= 0) return c;
  // The 5 x 5 window's normals carry the range noise, which biases point-to-plane ICP along weak directions.
  // A voxel with fewer than kMinNeighbours voxels within the radius (every return beyond about radius /
  // angular step, where the scan's spacing outgrows the radius) keeps its window normal instead of being
  // dropped: the far returns hold the rotations with a lever arm of metres (a corridor's pitch).
  const RegistrationCloud wide = WithRadiusNormals(c, normal_radius_m, kMinNeighbours);
  RegistrationCloud out;
  out.points = c.points;
  out.normals.reserve(c.size());
  size_t k = 0;  // WithRadiusNormals keeps the input order of the voxels it keeps
  for (size_t i = 0; i < c.size(); ++i) {
    const bool kept = k < wide.size() && wide.points[k] == c.points[i];
    out.normals.push_back(kept ? wide.normals[k++] : c.normals[i]);
  }
  return out;
}

}  // namespace recon
