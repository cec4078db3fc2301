// Analytic depth/colour rendering of planes and axis-aligned boxes for the fusion unit tests
// (exact ground truth, no dependency on the synthetic source).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"

namespace recon {
namespace test_scenes {

struct Plane {
  Eigen::Vector3d normal;  // unit
  double offset;           // points p with normal . p = offset
  double Distance(const Eigen::Vector3d& p) const { return std::abs(normal.dot(p) - offset); }
};

struct Box {
  Eigen::Vector3d lo, hi;  // axis-aligned, world
  // Signed distance (negative inside).
  double Sdf(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d c = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
    const Eigen::Vector3d q = (p - c).cwiseAbs() - h;
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
  }
};

struct Scene {
  std::vector<Plane> planes;
  std::vector<Box> boxes;
  cv::Vec3b plane_bgr{40, 160, 220};
  cv::Vec3b box_bgr{200, 90, 30};
};

// Ray o + s d (d with camera-frame z component 1, so s = depth z) against the scene.
inline bool Hit(const Scene& sc, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* z, cv::Vec3b* bgr) {
  double best = std::numeric_limits<double>::infinity();
  for (const Plane& p : sc.planes) {
    const double nd = p.normal.dot(d);
    if (std::abs(nd) < 1e-12) continue;
    const double s = (p.offset - p.normal.dot(o)) / nd;
    if (s > 1e-6 && s < best) {
      best = s;
      *bgr = sc.plane_bgr;
    }
  }
  for (const Box& b : sc.boxes) {
    double tmin = -std::numeric_limits<double>::infinity(), tmax = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      if (std::abs(d[k]) < 1e-15) {
        if (o[k] < b.lo[k] || o[k] > b.hi[k]) tmin = std::numeric_limits<double>::infinity();
        continue;
      }
      double t0 = (b.lo[k] - o[k]) / d[k], t1 = (b.hi[k] - o[k]) / d[k];
      if (t0 > t1) std::swap(t0, t1);
      tmin = std::max(tmin, t0);
      tmax = std::min(tmax, t1);
    }
    if (tmin <= tmax && tmin > 1e-6 && tmin < best) {
      best = tmin;
      *bgr = sc.box_bgr;
    }
  }
  if (!std::isfinite(best)) return false;
  *z = best;
  return true;
}

// Depth (CV_32FC1, m, 0 where nothing is hit) and colour (CV_8UC3 BGR) seen from world_from_cam,
// with optional Gaussian depth noise of sigma_m (seeded).
inline void Render(const Scene& sc, const Rigid3d& world_from_cam, const Intrinsics& K, cv::Mat* color, cv::Mat* depth,
                   double sigma_m = 0.0, uint64_t seed = 1) {
  *depth = cv::Mat::zeros(K.height, K.width, CV_32FC1);
  *color = cv::Mat(K.height, K.width, CV_8UC3, cv::Scalar(0, 0, 0));
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const Eigen::Matrix3d R = world_from_cam.R();
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d d = R * Eigen::Vector3d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
      double z;
      cv::Vec3b bgr;
      const double n = sigma_m > 0 ? sigma_m * noise(rng) : 0.0;
      if (!Hit(sc, world_from_cam.translation, d, &z, &bgr)) continue;
      depth->at<float>(v, u) = static_cast<float>(z + n);
      color->at<cv::Vec3b>(v, u) = bgr;
    }
}

// Camera at `eye` looking at `target` (camera z forward, y down, x right); `up` is world up.
inline Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up);
  if (x.norm() < 1e-6) x = z.cross(Eigen::Vector3d(1, 0, 0));
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return Rigid3d(R, eye);
}

inline Intrinsics SmallCamera() {
  Intrinsics K;
  K.width = 320;
  K.height = 240;
  K.fx = K.fy = 300.0;
  K.cx = 159.5;
  K.cy = 119.5;
  return K;
}

// A wall (plane z = z_m, world) seen by `frames` cameras in a row along world x (2 cm apart,
// looking along +z), with Gaussian depth noise of sigma_m (each frame its own seed): far-range
// Kinect-like data with an exact surface.
struct NoisyWall {
  Scene scene;
  Intrinsics K = SmallCamera();
  double z_m = 0;
  std::vector<Rigid3d> poses;
  std::vector<cv::Mat> colors, depths;
  // Signed distance of a world point to the wall, m: > 0 behind it as seen from the cameras.
  double Behind(const Eigen::Vector3f& p) const { return p.z() - z_m; }
};
inline NoisyWall MakeNoisyWall(double z_m, double sigma_m, int frames) {
  NoisyWall w;
  w.z_m = z_m;
  w.scene.planes.push_back({Eigen::Vector3d(0, 0, 1), z_m});
  for (int i = 0; i < frames; ++i) {
    const Eigen::Vector3d eye(0.02 * i - 0.01 * frames, 0.0, 0.0);
    w.poses.push_back(LookAt(eye, eye + Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, -1, 0)));
    cv::Mat col, dep;
    Render(w.scene, w.poses.back(), w.K, &col, &dep, sigma_m, 100 + i);
    w.colors.push_back(col);
    w.depths.push_back(dep);
  }
  return w;
}

}  // namespace test_scenes
}  // namespace recon
