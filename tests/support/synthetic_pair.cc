#include "tests/support/synthetic_pair.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "pipeline/core/error.h"

namespace recon {
namespace {

constexpr double kNoHit = std::numeric_limits<double>::infinity();

struct Plane {
  Eigen::Vector3d n;  // unit normal
  double d;           // n . x = d
};
struct Box {
  Eigen::Vector3d lo, hi;
};
struct Sphere {
  Eigen::Vector3d c;
  double r;
};

struct Scene {
  std::vector<Plane> planes;
  std::vector<Box> boxes;
  std::vector<Sphere> spheres;
};

const Scene& Room() {
  static const Scene s = [] {
    Scene sc;
    sc.planes.push_back({Eigen::Vector3d(0, 1, 0), 1.0});                                     // floor, y = 1
    sc.planes.push_back({Eigen::Vector3d(0, -1, 0), 1.6});                                    // ceiling, y = -1.6
    sc.planes.push_back({Eigen::Vector3d(0.25, 0.05, 1).normalized(), 3.1});                  // tilted back wall
    sc.planes.push_back({Eigen::Vector3d(-1, 0, 0), 2.0});                                    // left wall, x = -2
    sc.planes.push_back({Eigen::Vector3d(1, 0, 0.15).normalized(), 2.0});                     // right wall
    sc.planes.push_back({Eigen::Vector3d(0, 0, -1), 1.5});                                    // wall behind, z = -1.5
    sc.boxes.push_back({Eigen::Vector3d(-0.95, 0.2, 1.4), Eigen::Vector3d(-0.3, 1.0, 2.0)});  // on the floor
    sc.boxes.push_back({Eigen::Vector3d(0.4, -0.25, 0.95), Eigen::Vector3d(0.9, 0.45, 1.35)});
    sc.spheres.push_back({Eigen::Vector3d(-0.05, 0.3, 0.78), 0.22});
    sc.spheres.push_back({Eigen::Vector3d(1.05, -0.45, 2.2), 0.35});
    return sc;
  }();
  return s;
}

// Smallest ray parameter t > eps of o + t d hitting the scene.
double CastRay(const Scene& sc, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  constexpr double eps = 1e-9;
  double best = kNoHit;
  for (const Plane& p : sc.planes) {
    const double den = p.n.dot(d);
    if (std::abs(den) < 1e-12) continue;
    const double t = (p.d - p.n.dot(o)) / den;
    if (t > eps && t < best) best = t;
  }
  for (const Box& b : sc.boxes) {
    double t0 = -kNoHit, t1 = kNoHit;
    bool miss = false;
    for (int a = 0; a < 3 && !miss; ++a) {
      if (std::abs(d[a]) < 1e-12) {
        miss = o[a] < b.lo[a] || o[a] > b.hi[a];
        continue;
      }
      double ta = (b.lo[a] - o[a]) / d[a], tb = (b.hi[a] - o[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      miss = t0 > t1;
    }
    if (!miss && t0 > eps && t0 < best) best = t0;
  }
  for (const Sphere& s : sc.spheres) {
    const Eigen::Vector3d oc = o - s.c;
    const double a = d.squaredNorm(), b = oc.dot(d), c = oc.squaredNorm() - s.r * s.r;
    const double disc = b * b - a * c;
    if (disc < 0) continue;
    const double t = (-b - std::sqrt(disc)) / a;
    if (t > eps && t < best) best = t;
  }
  return best;
}

double KinectSigma(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

}  // namespace

cv::Mat RenderSyntheticDepth(const Intrinsics& K, const Rigid3d& world_from_cam) {
  const Scene& sc = Room();
  cv::Mat depth(K.height, K.width, CV_32FC1, cv::Scalar(0));
  const Eigen::Matrix3d R = world_from_cam.R();
  const Eigen::Vector3d o = world_from_cam.translation;
  for (int v = 0; v < K.height; ++v) {
    float* row = depth.ptr<float>(v);
    for (int u = 0; u < K.width; ++u) {
      // Camera ray with unit z: the ray parameter is the depth z.
      const Eigen::Vector3d dc((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
      const double t = CastRay(sc, o, R * dc);
      row[u] = std::isfinite(t) ? static_cast<float>(t) : 0.f;
    }
  }
  return depth;
}

SyntheticPair MakeSyntheticPair(const SyntheticPairOptions& opts, uint64_t seed) {
  RECON_CHECK(opts.num_matches >= 0 && opts.outlier_fraction >= 0 && opts.outlier_fraction <= 1);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> unif(0.0, 1.0);
  SyntheticPair out;
  const Intrinsics& K = opts.intrinsics;
  out.intrinsics = K;
  const Eigen::Matrix3d Rm =
      Eigen::AngleAxisd(opts.rotation_deg * M_PI / 180.0, opts.rotation_axis.normalized()).toRotationMatrix();
  out.target_from_source = Rigid3d(Rm, opts.translation_m);
  const cv::Mat clean_s = RenderSyntheticDepth(K, Rigid3d());
  const cv::Mat clean_t = RenderSyntheticDepth(K, out.target_from_source.Inverse());

  auto noisy = [&](const cv::Mat& clean) {
    cv::Mat d = clean.clone();
    for (int v = 0; v < d.rows; ++v) {
      float* row = d.ptr<float>(v);
      for (int u = 0; u < d.cols; ++u) {
        const double n = gauss(rng), h = unif(rng);  // always two draws per pixel: stable streams
        if (row[u] <= 0.f) continue;
        if (h < opts.hole_fraction) {
          row[u] = 0.f;
          continue;
        }
        row[u] = static_cast<float>(std::max(0.05, row[u] + opts.depth_noise_scale * KinectSigma(row[u]) * n));
      }
    }
    return d;
  };
  out.depth_s = noisy(clean_s);
  out.depth_t = noisy(clean_t);

  // Source keypoints visible in the target, with their true target pixels.
  std::vector<Eigen::Vector2f> true_t;
  int attempts = 0;
  while (static_cast<int>(out.pixels_s.size()) < opts.num_matches && attempts < 200 * (opts.num_matches + 1)) {
    ++attempts;
    const double u = unif(rng) * (K.width - 1), v = unif(rng) * (K.height - 1);
    const float z = clean_s.at<float>(static_cast<int>(std::lround(v)), static_cast<int>(std::lround(u)));
    if (!(z >= opts.min_depth_m && z <= opts.max_depth_m)) continue;
    // Exact point: intersect the keypoint's own ray (sub-pixel) with the scene.
    const Eigen::Vector3d dc((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
    const double zs = CastRay(Room(), Eigen::Vector3d::Zero(), dc);
    if (!std::isfinite(zs)) continue;
    const Eigen::Vector3d ps = dc * zs;
    const Eigen::Vector3d pt = out.target_from_source * ps;
    if (pt.z() <= 0.1) continue;
    const Eigen::Vector2d q = K.Project(pt);
    if (!K.InImage(q.x(), q.y())) continue;
    const float zt = clean_t.at<float>(static_cast<int>(std::lround(q.y())), static_cast<int>(std::lround(q.x())));
    if (!(std::abs(zt - pt.z()) < 0.02 + 0.02 * pt.z())) continue;  // occluded in the target
    out.pixels_s.emplace_back(static_cast<float>(u), static_cast<float>(v));
    out.true_points_s.push_back(ps);
    const double nu = q.x() + opts.pixel_noise_px * gauss(rng), nv = q.y() + opts.pixel_noise_px * gauss(rng);
    true_t.emplace_back(static_cast<float>(std::clamp(nu, 0.0, K.width - 1.0)),
                        static_cast<float>(std::clamp(nv, 0.0, K.height - 1.0)));
  }
  const int n = static_cast<int>(out.pixels_s.size());
  out.pixels_t = true_t;
  out.inlier.assign(n, true);
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  const int n_out = static_cast<int>(std::lround(opts.outlier_fraction * n));
  for (int a = 0; a < n_out; ++a) {
    const int k = order[a];
    out.inlier[k] = false;
    Eigen::Vector2f p;
    do {
      p = Eigen::Vector2f(static_cast<float>(unif(rng) * (K.width - 1)),
                          static_cast<float>(unif(rng) * (K.height - 1)));
    } while ((p - true_t[k]).norm() < opts.outlier_min_offset_px);
    out.pixels_t[k] = p;
  }
  out.matches.resize(n);
  for (int k = 0; k < n; ++k) out.matches[k] = Match{k, k, 0.f};
  return out;
}

}  // namespace recon
