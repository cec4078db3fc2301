// Synthetic sparse 3-D feature-point images with exact ground truth (seed 001: ~300 points per
// image from a stereo camera looking at a scene of objects). Header-only and without gtest, so
// unit tests and benchmarks/accuracy programs share it.
//
// A world: boxes, spheres and cylinders (random sizes) standing on the ground, scattered along a
// path (a straight strip or a ring), and ground points; points uniform on the surfaces. World
// frame: x, y horizontal, z up, metres. A view: the world points within max_range_m of the
// sensor (and inside its horizontal field of view), in the sensor frame, randomly subsampled
// to at most max_points, with isotropic Gaussian noise. Deterministic for a given seed.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "pipeline/core/types.h"

namespace recon::testing {

struct FeatureWorldOptions {
  bool ring = false;            // objects along a ring of radius ring_radius_m (else a strip along +x)
  double ring_radius_m = 5.0;   // ring: radius of the path
  double length_m = 4.0;        // strip: length along x
  double width_m = 3.0;         // width of the band the objects stand in (across the path)
  double objects_per_m = 2.0;   // objects per metre of path
  double points_per_m2 = 40.0;  // surface sampling density
  uint64_t seed = 1;
};

inline std::vector<Eigen::Vector3d> MakeFeatureWorld(const FeatureWorldOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> pts;
  const double path_len = o.ring ? 2.0 * M_PI * o.ring_radius_m : o.length_m;
  // Position along the path (s) and across it (w, metres) -> world (x, y).
  auto place = [&](double s, double w) -> Eigen::Vector2d {
    if (!o.ring) return {s, w};
    const double a = s / o.ring_radius_m, r = o.ring_radius_m + w;
    return {r * std::cos(a), r * std::sin(a)};
  };
  auto sample_count = [&](double area) {
    const double n = area * o.points_per_m2;
    int k = int(n);
    if (u(rng) < n - k) ++k;
    return k;
  };
  // Sparse ground points (a few texture features).
  const int n_ground = sample_count(0.15 * path_len * o.width_m);
  for (int i = 0; i < n_ground; ++i) {
    const Eigen::Vector2d p = place(u(rng) * path_len, (u(rng) - 0.5) * o.width_m);
    pts.push_back({p.x(), p.y(), 0.0});
  }
  const int n_obj = std::max(1, int(path_len * o.objects_per_m));
  for (int k = 0; k < n_obj; ++k) {
    const Eigen::Vector2d c = place((k + u(rng)) * path_len / n_obj, (u(rng) - 0.5) * o.width_m);
    const int type = int(u(rng) * 3.0);
    const double yaw = u(rng) * 2.0 * M_PI;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    if (type == 0) {  // box, sides a x b x h
      const Eigen::Vector3d half(0.1 + 0.3 * u(rng), 0.1 + 0.3 * u(rng), 0.1 + 0.4 * u(rng));
      const double area = 8 * (half.x() * half.y() + half.x() * half.z() + half.y() * half.z());
      const int n = sample_count(area);
      for (int i = 0; i < n; ++i) {
        Eigen::Vector3d q(2 * u(rng) - 1, 2 * u(rng) - 1, 2 * u(rng) - 1);
        const int face = int(u(rng) * 3.0);
        q(face) = q(face) < 0 ? -1 : 1;
        if (face == 2 && q(2) < 0) q(2) = 1;  // no bottom face: it stands on the ground
        q = q.cwiseProduct(half);
        q.z() += half.z();
        pts.push_back(R * q + Eigen::Vector3d(c.x(), c.y(), 0));
      }
    } else if (type == 1) {  // sphere of radius r resting on the ground
      const double r = 0.1 + 0.25 * u(rng);
      const int n = sample_count(4 * M_PI * r * r);
      for (int i = 0; i < n; ++i) {
        const double z = 2 * u(rng) - 1, a = 2 * M_PI * u(rng), s = std::sqrt(1 - z * z);
        pts.push_back(Eigen::Vector3d(c.x(), c.y(), r) + r * Eigen::Vector3d(s * std::cos(a), s * std::sin(a), z));
      }
    } else {  // upright cylinder, radius r, height h, with its top
      const double r = 0.05 + 0.2 * u(rng), h = 0.3 + 0.9 * u(rng);
      const double side = 2 * M_PI * r * h, top = M_PI * r * r;
      const int n = sample_count(side + top);
      for (int i = 0; i < n; ++i) {
        const double a = 2 * M_PI * u(rng);
        if (u(rng) * (side + top) < side) {
          pts.push_back({c.x() + r * std::cos(a), c.y() + r * std::sin(a), h * u(rng)});
        } else {
          const double rr = r * std::sqrt(u(rng));
          pts.push_back({c.x() + rr * std::cos(a), c.y() + rr * std::sin(a), h});
        }
      }
    }
  }
  return pts;
}

struct FeatureViewOptions {
  double max_range_m = 3.0;      // points farther from the sensor are not seen
  double half_fov_deg = 180.0;   // horizontal half field of view about the sensor's +x axis (180 = all round)
  int max_points = 300;          // random subsample to at most this many
  double noise_sigma_m = 0.002;  // per-axis Gaussian noise
  uint64_t seed = 1;
};

// world points -> sensor frame (sensor_from_world = world_from_sensor^-1), visible ones only.
inline std::vector<Eigen::Vector3d> ViewFeatureWorld(const std::vector<Eigen::Vector3d>& world,
                                                     const Rigid3d& world_from_sensor, const FeatureViewOptions& o) {
  std::mt19937_64 rng(o.seed);
  const Rigid3d sensor_from_world = world_from_sensor.Inverse();
  std::vector<Eigen::Vector3d> seen;
  const double cos_fov = std::cos(o.half_fov_deg * M_PI / 180.0);
  for (const Eigen::Vector3d& p : world) {
    const Eigen::Vector3d q = sensor_from_world * p;
    if (q.norm() > o.max_range_m) continue;
    const Eigen::Vector2d h(q.x(), q.y());
    if (o.half_fov_deg < 180.0 && (h.norm() < 1e-9 || h.x() / h.norm() < cos_fov)) continue;
    seen.push_back(q);
  }
  std::shuffle(seen.begin(), seen.end(), rng);
  if (int(seen.size()) > o.max_points) seen.resize(o.max_points);
  std::normal_distribution<double> n(0.0, o.noise_sigma_m);
  for (Eigen::Vector3d& q : seen) q += Eigen::Vector3d(n(rng), n(rng), n(rng));
  return seen;
}

// Sensor poses along the world's path: count poses, step_m apart, at height height_m, looking along
// the path (+x of the sensor = direction of travel; z up). On a ring the poses go counter-clockwise.
inline std::vector<Rigid3d> PathPoses(const FeatureWorldOptions& w, int count, double step_m, double height_m = 0.5) {
  std::vector<Rigid3d> out;
  for (int k = 0; k < count; ++k) {
    const double s = k * step_m;
    if (!w.ring) {
      out.emplace_back(Eigen::Quaterniond::Identity(), Eigen::Vector3d(s, 0, height_m));
    } else {
      const double a = s / w.ring_radius_m;
      out.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(a + M_PI / 2, Eigen::Vector3d::UnitZ())),
                       Eigen::Vector3d(w.ring_radius_m * std::cos(a), w.ring_radius_m * std::sin(a), height_m));
    }
  }
  return out;
}

// Two ~300-point images of one 2.5 m x 2.5 m strip world from the same sensor pose (1.25, 0, 0.5),
// independently subsampled and noised (seed 001's registration without an initial guess: the
// caller moves the second by the motion under test). Deterministic for a given seed.
struct SparseViewPair {
  std::vector<Eigen::Vector3d> a, b;
};
inline SparseViewPair SparseFeatureViews(uint64_t seed) {
  FeatureWorldOptions w;
  w.length_m = 2.5;
  w.width_m = 2.5;
  w.seed = seed;
  const std::vector<Eigen::Vector3d> world = MakeFeatureWorld(w);
  FeatureViewOptions v;
  v.max_range_m = 10.0;
  const Rigid3d sensor(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1.25, 0, 0.5));
  SparseViewPair p;
  v.seed = seed * 2 + 1;
  p.a = ViewFeatureWorld(world, sensor, v);
  v.seed = seed * 2 + 2;
  p.b = ViewFeatureWorld(world, sensor, v);
  return p;
}

}  // namespace recon::testing
