#include "pipeline/calib/synthetic_rig.h"

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "pipeline/calib/extrinsic_calibration.h"

namespace recon {
namespace {

struct Board {
  double x, y0, y1, z0, z1;  // plane x = const, laser frame
  uint8_t grey;
};

std::vector<Board> MakeBoards(const SyntheticRigOptions& o, int frame) {
  std::mt19937_64 rng(o.seed * 1000003ULL + static_cast<uint64_t>(frame));
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<Board> b;
  for (int i = 0; i < o.boards; ++i) {
    Board k;
    k.x = 3 + 12 * U(rng);
    const double yc = (U(rng) - 0.5) * 1.6 * k.x, zc = (U(rng) - 0.5) * 0.5 * k.x;
    const double hw = 0.2 + 1.0 * U(rng), hh = 0.2 + 0.8 * U(rng);
    k.y0 = yc - hw;
    k.y1 = yc + hw;
    k.z0 = o.vertical_only ? -1e3 : zc - hh;
    k.z1 = o.vertical_only ? 1e3 : zc + hh;
    k.grey = static_cast<uint8_t>(90 + (i * 53) % 160);
    b.push_back(k);
  }
  return b;
}

// Nearest hit along origin + t dir (t > 0): range parameter and grey value.
bool Cast(const std::vector<Board>& boards, double wall, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
          double* t_hit, uint8_t* grey) {
  double best = 1e300;
  uint8_t g = 0;
  if (d.x() > 1e-9) {
    best = (wall - o.x()) / d.x();
    g = 35;
  }
  for (const Board& b : boards) {
    if (std::abs(d.x()) < 1e-12) continue;
    const double t = (b.x - o.x()) / d.x();
    if (t <= 0 || t >= best) continue;
    const Eigen::Vector3d p = o + t * d;
    if (p.y() < b.y0 || p.y() > b.y1 || p.z() < b.z0 || p.z() > b.z1) continue;
    best = t;
    g = b.grey;
  }
  if (best == 1e300 || best <= 0) return false;
  *t_hit = best;
  *grey = g;
  return true;
}

}  // namespace

Eigen::Matrix4d ForwardCameraFromLidar() {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  return T;
}

SyntheticRigOptions VgaSyntheticRig(double range_sigma_m) {
  SyntheticRigOptions o;
  o.camera.width = 640;
  o.camera.height = 480;
  o.camera.fx = o.camera.fy = 500;
  o.camera.cx = 319.5;
  o.camera.cy = 239.5;
  o.range_sigma_m = range_sigma_m;
  return o;
}

Eigen::Matrix4d SyntheticRigTruth() {
  Eigen::Matrix4d T = PerturbExtrinsic(ForwardCameraFromLidar(), 1.0, -2.0, 0.5);
  T.topRightCorner<3, 1>() = Eigen::Vector3d(0.12, -0.25, -0.08);
  return T;
}

SyntheticRigFrame RenderSyntheticRigFrame(const SyntheticRigOptions& o, const Eigen::Matrix4d& T, int frame) {
  const std::vector<Board> boards = MakeBoards(o, frame);
  SyntheticRigFrame f;
  const Intrinsics& K = o.camera;
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d C = -R.transpose() * T.topRightCorner<3, 1>();  // camera centre, laser frame
  f.grey.create(K.height, K.width, CV_8UC1);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      int sum = 0;
      for (int s = 0; s < 4; ++s) {
        const double uu = u - 0.25 + 0.5 * (s % 2), vv = v - 0.25 + 0.5 * (s / 2);
        const Eigen::Vector3d d = R.transpose() * Eigen::Vector3d((uu - K.cx) / K.fx, (vv - K.cy) / K.fy, 1);
        double t = 0;
        uint8_t g = 0;
        if (Cast(boards, o.wall_distance_m, C, d, &t, &g)) sum += g;
      }
      f.grey.at<uint8_t>(v, u) = static_cast<uint8_t>(sum / 4);
    }
  const int cols = static_cast<int>(std::lround(2 * o.azimuth_half_deg / o.azimuth_step_deg)) + 1;
  std::mt19937_64 rng(o.seed * 7919ULL + static_cast<uint64_t>(frame));
  std::normal_distribution<double> N(0, 1);
  LaserScan& s = f.scan;
  s.width = cols;
  s.height = o.rings;
  s.line_length = cols;
  for (int r = 0; r < o.rings; ++r) {
    const double el =
        (o.elevation_max_deg - (o.elevation_max_deg - o.elevation_min_deg) * r / (o.rings - 1)) * M_PI / 180;
    for (int c = 0; c < cols; ++c) {
      const double az = (o.azimuth_half_deg - c * o.azimuth_step_deg) * M_PI / 180;
      const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      double t = 0;
      uint8_t g = 0;
      if (Cast(boards, o.wall_distance_m, Eigen::Vector3d::Zero(), d, &t, &g)) {
        if (o.range_sigma_m > 0) t += o.range_sigma_m * N(rng);
        s.points.push_back((t * d).cast<float>());
        s.valid.push_back(1);
        if (o.reflectance) s.intensity.push_back(static_cast<float>((g * 37 + 11) % 251));
      } else {
        s.points.push_back(Eigen::Vector3f::Zero());
        s.valid.push_back(0);
        if (o.reflectance) s.intensity.push_back(0);
      }
    }
  }
  return f;
}

}  // namespace recon
