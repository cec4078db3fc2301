#include "pipeline/sources/synthetic_laser.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <random>

#include "pipeline/core/error.h"
#include "pipeline/core/seed.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/synthetic_options.h"
#include "pipeline/sources/synthetic_session.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Slab test of the ray against an axis-aligned box; t of the entry point in (0, max_t] or -1.
double RayAabb(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const SyntheticBox& b, double max_t) {
  double t0 = 0, t1 = max_t;
  for (int k = 0; k < 3; ++k) {
    const double lo = b.center[k] - b.half_extent[k], hi = b.center[k] + b.half_extent[k];
    if (std::abs(d[k]) < 1e-15) {
      if (o[k] < lo || o[k] > hi) return -1;
      continue;
    }
    double a = (lo - o[k]) / d[k], c = (hi - o[k]) / d[k];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
    if (t0 > t1) return -1;
  }
  return t0 > 0 ? t0 : -1;
}

double Uniform01(uint64_t bits) { return double(bits >> 11) * (1.0 / 9007199254740992.0); }

}  // namespace

void SyntheticLaserOptions::Check(const std::string& prefix) const {
  if (sensor != "tilting_2d" && sensor != "rings32")
    throw ConfigError("must be tilting_2d or rings32, got '" + sensor + "'", prefix + "sensor");
  if (points_per_line < 2) throw ConfigError("must be >= 2", prefix + "points_per_line");
  if (lines < 2) throw ConfigError("must be >= 2", prefix + "lines");
  if (azimuth_steps < 8) throw ConfigError("must be >= 8", prefix + "azimuth_steps");
  if (!(elevation_max_deg > elevation_min_deg))
    throw ConfigError(fmt::format("must be > elevation_min_deg ({})", elevation_min_deg), prefix + "elevation_max_deg");
  if (!(range_sigma_m >= 0)) throw ConfigError("must be >= 0 m", prefix + "range_sigma_m");
  // The scans are stored as uos files, where 32.767 m means no return.
  if (!(max_range_m > 0 && max_range_m <= 32.0)) throw ConfigError("must be in (0, 32] m", prefix + "max_range_m");
  if (!(no_return_fraction >= 0 && no_return_fraction < 1))
    throw ConfigError("must be in [0, 1)", prefix + "no_return_fraction");
  if (people < 0) throw ConfigError("must be >= 0", prefix + "people");
}

Rigid3d SyntheticLaserCamFromSensor(const SyntheticLaserOptions& o) {
  if (o.sensor != "rings32") return Rigid3d();
  Eigen::Matrix3d R;  // columns: Velodyne x (forward) = cam z, y (left) = cam -x, z (up) = cam -y
  R << 0, -1, 0,      //
      0, 0, -1,       //
      1, 0, 0;
  return Rigid3d(R, Eigen::Vector3d::Zero());
}

Eigen::Vector3d SyntheticLaserBeam(const SyntheticLaserOptions& o, int row, int col) {
  if (o.sensor == "rings32") {
    const double el = (o.elevation_max_deg - row * (o.elevation_max_deg - o.elevation_min_deg) / 31.0) * kDeg;
    const double az = M_PI - (col + 0.5) * 2 * M_PI / o.azimuth_steps;
    return Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  }
  const double a = (o.fan_deg / 2 - col * o.fan_deg / o.points_per_line) * kDeg;  // + = right
  const double t = (-o.tilt_deg / 2 + row * o.tilt_deg / (o.lines - 1)) * kDeg;   // + = up
  return Eigen::Vector3d(std::sin(a), -std::cos(a) * std::sin(t), std::cos(a) * std::cos(t));
}

std::vector<SyntheticBox> SyntheticPeople(const SyntheticScene& scene, const SyntheticLaserOptions& o, double t_s) {
  std::vector<SyntheticBox> out;
  const double d = scene.options().wall_distance_m;
  const double x_lo = scene.room_min().x() + 0.3, x_hi = scene.room_max().x() - 0.3, span = x_hi - x_lo;
  for (int i = 0; i < o.people; ++i) {
    const uint64_t h = MixSeed64(MixSeed64(o.seed ^ 0x9E0B1Eull) + uint64_t(i) * 0x9E3779B97F4A7C15ull);
    const double u0 = Uniform01(h), u1 = Uniform01(MixSeed64(h)), dir = (MixSeed64(h ^ 1) & 1) ? 1.0 : -1.0;
    // Walk back and forth across the room (a triangle wave), between the sensor and the front wall.
    double s = std::fmod(u0 * 2 * span + dir * o.person_speed_m_s * t_s, 2 * span);
    if (s < 0) s += 2 * span;
    SyntheticBox b;
    b.half_extent = Eigen::Vector3d(0.25, 0.15, 0.9);
    b.center = Eigen::Vector3d(x_lo + (s < span ? s : 2 * span - s), -d * (0.25 + 0.45 * u1), 0.9);
    out.push_back(b);
  }
  return out;
}

LaserScan RenderSyntheticLaserScan(const SyntheticScene& scene, const Rigid3d& world_from_sensor,
                                   const SyntheticLaserOptions& o, int frame_index, double t_s) {
  return RenderSyntheticLaserScan(scene, world_from_sensor, o, frame_index, t_s, {});
}

LaserScan RenderSyntheticLaserScan(const SyntheticScene& scene, const Rigid3d& world_from_sensor,
                                   const SyntheticLaserOptions& o, int frame_index, double t_s,
                                   const SyntheticLaserObstacles& obstacles) {
  o.Check();
  const int rows = o.rows(), cols = o.cols();
  LaserScan s;
  s.points.assign(size_t(rows) * cols, Eigen::Vector3f::Zero());
  s.valid.assign(s.points.size(), 0);
  s.width = rows * cols;
  s.line_length = cols;
  const std::vector<SyntheticBox> people = SyntheticPeople(scene, o, t_s);
  const Eigen::Matrix3d R = world_from_sensor.R();
  const Eigen::Vector3d origin = world_from_sensor.translation;
  const uint64_t frame_seed = MixSeed64(MixSeed64(o.seed) ^ (uint64_t(uint32_t(frame_index)) * 0xD1B54A32D192ED03ull));
#pragma omp parallel for schedule(static)
  for (int r = 0; r < rows; ++r) {
    // One generator per row: the same numbers for any thread count.
    std::mt19937_64 rng(MixSeed64(frame_seed + uint64_t(r)));
    std::normal_distribution<double> noise(0.0, 1.0);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<SyntheticBox> row_people = people;
    if (obstacles) {
      const std::vector<SyntheticBox> extra = obstacles(r);
      row_people.insert(row_people.end(), extra.begin(), extra.end());
    }
    for (int c = 0; c < cols; ++c) {
      const Eigen::Vector3d beam = SyntheticLaserBeam(o, r, c);
      const double n = noise(rng), drop = u(rng);
      const Eigen::Vector3d dir = R * beam;
      double range = -1;
      SyntheticRayHit hit;
      if (scene.Intersect(origin, dir, o.max_range_m, &hit)) range = hit.t;
      for (const SyntheticBox& b : row_people) {
        const double t = RayAabb(origin, dir, b, range > 0 ? range : o.max_range_m);
        if (t > 0 && (range < 0 || t < range)) range = t;
      }
      const size_t i = size_t(r) * cols + c;
      if (range < 0 || drop < o.no_return_fraction) {
        s.points[i] = (o.max_range_m * beam).cast<float>();
        continue;
      }
      range += o.range_sigma_m * n;
      s.points[i] = (range * beam).cast<float>();
      s.valid[i] = 1;
    }
  }
  return s;
}

Eigen::Matrix4d RigidToUosMatrix(const Rigid3d& t) {
  const Eigen::Matrix3d D = Eigen::Vector3d(1, -1, 1).asDiagonal();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = D * t.R() * D;
  m.topRightCorner<3, 1>() = 100.0 * (D * t.translation);
  return m;
}

void WriteSyntheticLaserFolder(const SyntheticOptions& scene_opts, const SyntheticLaserOptions& o,
                               const std::string& dir) {
  o.Check();
  const SyntheticSession session(scene_opts);
  const Rigid3d cam_from_sensor = SyntheticLaserCamFromSensor(o);
  MakeDirs(dir);
  for (int i = 0; i < session.num_frames(); ++i) {
    const Rigid3d world_from_sensor = session.trajectory()[size_t(i)] * cam_from_sensor;
    const double t_s = i / scene_opts.fps;
    const LaserScan scan = RenderSyntheticLaserScan(session.scene(), world_from_sensor, o, i, t_s);
    const std::string stem = JoinPath(dir, fmt::format("scan{:03d}", i));
    WriteUosScan(stem + ".3d", scan);
    const Eigen::Matrix4d m = RigidToUosMatrix(world_from_sensor);
    std::string line;
    for (int k = 0; k < 16; ++k) line += fmt::format("{:.17g} ", m(k % 4, k / 4));  // OpenGL column-major
    WriteFileAtomic(stem + ".frames", line + "2\n");
  }
}

SyntheticLaserOptions SyntheticLaserOptionsFromSession(const JobSpec& job, const SessionSpec& s) {
  SyntheticLaserOptions o;
  const std::string key = "sessions." + s.name + ".synthetic_laser";
  ReadOptions(s.synthetic_laser, key, job.file, &o);
  CheckUnder(
      key + ".", [&] { o.Check(""); }, job.file, s.line);
  return o;
}

std::string ResolvedSyntheticLaserYaml(const JobSpec& job, const SessionSpec& s) {
  return "synthetic:\n" + ResolvedSyntheticYaml(job, s) + "\nsynthetic_laser:\n" +
         OptionsToYaml(SyntheticLaserOptionsFromSession(job, s)) +
         "\nrevision: " + std::to_string(kSyntheticLaserRevision) + "\n";
}

bool EnsureSyntheticLaserFolder(const JobSpec& job, const SessionSpec& s) {
  const std::string text = ResolvedSyntheticLaserYaml(job, s);
  const std::string marker = JoinPath(s.path, "synthetic_laser.yaml");
  if (FileExists(marker) && ReadFileToString(marker) == text) return false;
  WriteSyntheticLaserFolder(SyntheticOptionsFromSession(job, s), SyntheticLaserOptionsFromSession(job, s), s.path);
  WriteFileAtomic(marker, text);
  return true;
}

}  // namespace recon
