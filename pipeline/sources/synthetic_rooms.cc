#include "pipeline/sources/synthetic_rooms.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/seed.h"

namespace recon {
namespace {

double Uniform(uint64_t h, double a, double b) { return a + (b - a) * double(MixSeed64(h) >> 11) * 0x1.0p-53; }

SyntheticBox Person(const SyntheticScene& scene, double x, double y) {
  SyntheticBox b;
  b.half_extent = Eigen::Vector3d(0.25, 0.15, 0.9);
  const Eigen::Vector3d lo = scene.room_min(), hi = scene.room_max();
  b.center = Eigen::Vector3d(std::clamp(x, lo.x() + 0.3, hi.x() - 0.3), std::clamp(y, lo.y() + 0.3, hi.y() - 0.3), 0.9);
  return b;
}

// Horizontal forward direction (world) of a camera-convention sensor.
Eigen::Vector2d Forward(const Rigid3d& world_from_sensor) {
  const Eigen::Vector3d f = world_from_sensor.R().col(2);
  return Eigen::Vector2d(f.x(), f.y()).normalized();
}

}  // namespace

std::vector<SyntheticSceneOptions> MakeSyntheticRooms(int n, uint64_t seed) {
  std::vector<SyntheticSceneOptions> rooms;
  for (int i = 0; i < n; ++i) {
    const uint64_t h = MixSeed64(seed * 0x9E3779B97F4A7C15ull + uint64_t(i));
    SyntheticSceneOptions o;
    o.seed = MixSeed64(h ^ 0xF0F0);
    o.wall_distance_m = Uniform(h ^ 1, 2.5, 6.0);
    const double band = Uniform(h ^ 2, 0.0, 4.0);
    o.camera_x_min_m = -0.5 * band;
    o.camera_x_max_m = 0.5 * band;
    o.room_height_m = Uniform(h ^ 3, 2.5, 3.6);
    o.camera_height_m = Uniform(h ^ 4, 1.0, 1.6);
    o.camera_z_min_m = o.camera_z_max_m = o.camera_height_m;
    o.texel_m = o.far_texel_m = 0.05;
    rooms.push_back(o);
  }
  return rooms;
}

Rigid3d RoomSpot(const SyntheticScene& scene, double dx_m, double dy_m, double yaw_deg) {
  const SyntheticSceneOptions& o = scene.options();
  // Camera convention looking along world +y: x right = world x, y down = world -z, z = world y.
  Eigen::Matrix3d look;
  look << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  const double yaw = yaw_deg * M_PI / 180.0;
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d c(0.5 * (o.camera_x_min_m + o.camera_x_max_m) + dx_m, -o.wall_distance_m + dy_m,
                          o.camera_height_m);
  return Rigid3d(Eigen::Matrix3d(turn * look), c);
}

std::vector<SyntheticBox> StandingPeople(const SyntheticScene& scene, const Rigid3d& world_from_sensor, int count,
                                         double distance_m, uint64_t seed) {
  std::vector<SyntheticBox> out;
  const Eigen::Vector2d f = Forward(world_from_sensor), left(-f.y(), f.x());
  const Eigen::Vector3d c = world_from_sensor.translation;
  for (int i = 0; i < count; ++i) {
    const double slot = count == 1 ? 0.0 : -60.0 + 120.0 * i / (count - 1);
    const double bearing = (slot + Uniform(MixSeed64(seed) + uint64_t(i), -10.0, 10.0)) * M_PI / 180.0;
    const Eigen::Vector2d d = std::cos(bearing) * f + std::sin(bearing) * left;
    out.push_back(Person(scene, c.x() + distance_m * d.x(), c.y() + distance_m * d.y()));
  }
  return out;
}

std::vector<SyntheticBox> WalkingPeople(const SyntheticScene& scene, const Rigid3d& world_from_sensor, int count,
                                        double speed_m_s, double t_s, uint64_t seed) {
  std::vector<SyntheticBox> out;
  const Eigen::Vector2d f = Forward(world_from_sensor), left(-f.y(), f.x());
  const Eigen::Vector3d c = world_from_sensor.translation;
  for (int i = 0; i < count; ++i) {
    const uint64_t h = MixSeed64(MixSeed64(seed ^ 0x3A1C) + uint64_t(i));
    const double r = Uniform(h ^ 1, 1.5, 4.0), b = Uniform(h ^ 2, -1.0, 1.0), heading = Uniform(h ^ 3, 0, 2 * M_PI);
    const Eigen::Vector2d start = Eigen::Vector2d(c.x(), c.y()) + r * (std::cos(b) * f + std::sin(b) * left);
    const Eigen::Vector2d p = start + speed_m_s * t_s * Eigen::Vector2d(std::cos(heading), std::sin(heading));
    out.push_back(Person(scene, p.x(), p.y()));
  }
  return out;
}

}  // namespace recon
