// Synthetic laser scans of the synthetic room (synthetic_scene.h) along the synthetic trajectories
// (synthetic.h MakeTrajectory), with exact sensor poses: the ground truth for laser tests.
//
// Sensors (SyntheticLaserOptions::sensor):
//  - "tilting_2d": a SICK LMS 291 style 2-D scanner on a tilting unit, as in Zhuang et al.: each
//    scan line is a horizontal fan of points_per_line beams over fan_deg (0.5 deg steps: 360 beams
//    over 180 deg), from the sensor's right (+x) to its left; lines tilt from -tilt_deg / 2 (down)
//    to +tilt_deg / 2 (up). Sensor frame = the camera frame (x right, y down, z forward), so the
//    sensor pose is the trajectory's camera pose.
//  - "rings32": a 32-beam spinning sensor, elevations evenly from elevation_min_deg to
//    elevation_max_deg, azimuth_steps firings per turn. Sensor frame x forward, y left, z up
//    (Velodyne), mounted at the camera: world_from_sensor = world_from_cam * cam_from_velodyne.
//    Points in ring-major order (highest beam first; within a ring, azimuth from +180 deg
//    decreasing), so the organised layout with line_length = azimuth_steps is the range image.
// Range noise: Gaussian, range_sigma_m along the beam. No-returns: beams hitting nothing within
// max_range_m, and a random share no_return_fraction; they stay in place (scanner order) as invalid
// points at max_range_m along the beam. Moving people: person-sized boxes (0.5 x 0.3 x 1.8 m) that
// walk across the room in front of the sensor, person_speed_m_s along world x per frame second.
// Everything is seeded by (seed, frame index): same options, same bytes.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/config/options.h"
#include "pipeline/core/types.h"
#include "pipeline/sources/laser_scan.h"
#include "pipeline/sources/synthetic.h"

namespace recon {

struct SyntheticLaserOptions {
  std::string sensor = "tilting_2d";  // tilting_2d | rings32
  int points_per_line = 360;          // tilting_2d: beams per scan line
  double fan_deg = 180.0;             // tilting_2d: fan of a scan line, deg
  int lines = 150;                    // tilting_2d: scan lines per scan
  double tilt_deg = 50.0;             // tilting_2d: tilt range of the lines, deg
  int azimuth_steps = 1800;           // rings32: firings per turn
  double elevation_min_deg = -30.0;   // rings32: lowest beam, deg
  double elevation_max_deg = 10.0;    // rings32: highest beam, deg
  double range_sigma_m = 0.01;        // Gaussian range noise, m (0 = exact)
  double max_range_m = 30.0;          // farther hits are no-returns, m
  double no_return_fraction = 0.0;    // random share of beams without a return, [0, 1)
  int people = 0;                     // moving person-sized boxes
  double person_speed_m_s = 0.5;      // walking speed along world x, m/s
  uint64_t seed = 1;                  // noise, no-returns and people
  int rows() const { return sensor == "rings32" ? 32 : lines; }
  int cols() const { return sensor == "rings32" ? azimuth_steps : points_per_line; }
  // Throws ConfigError naming "<prefix><field>".
  void Check(const std::string& prefix = "synthetic_laser.") const;
};

template <class V> void Visit(V& v, SyntheticLaserOptions& o) {
  v("sensor", o.sensor, "", "tilting_2d (SICK LMS 291 on a tilting unit) or rings32 (32-beam spinning)",
    OneOf({"tilting_2d", "rings32"}));
  v("points_per_line", o.points_per_line, "beams", "tilting_2d: beams per scan line", Min(2));
  v("fan_deg", o.fan_deg, "deg", "tilting_2d: fan of a scan line", Range(1, 359));
  v("lines", o.lines, "lines", "tilting_2d: scan lines per scan", Min(2));
  v("tilt_deg", o.tilt_deg, "deg", "tilting_2d: tilt range of the lines", Range(0.1, 179));
  v("azimuth_steps", o.azimuth_steps, "firings", "rings32: firings per turn", Min(8));
  v("elevation_min_deg", o.elevation_min_deg, "deg", "rings32: lowest beam", Range(-89, 89));
  v("elevation_max_deg", o.elevation_max_deg, "deg", "rings32: highest beam", Range(-89, 89));
  v("range_sigma_m", o.range_sigma_m, "m", "Gaussian range noise", Min(0));
  v("max_range_m", o.max_range_m, "m", "farther hits are no-returns", Positive());
  v("no_return_fraction", o.no_return_fraction, "", "random share of beams without a return", Range(0, 0.999));
  v("people", o.people, "", "moving person-sized boxes", Min(0));
  v("person_speed_m_s", o.person_speed_m_s, "m/s", "walking speed of the people", Min(0));
  v("seed", o.seed, "", "noise, no-returns and people");
}

// Sensor-from-camera rotation of the sensor (identity for tilting_2d).
Rigid3d SyntheticLaserCamFromSensor(const SyntheticLaserOptions& o);
// Unit beam of pixel (row, col) in the sensor frame.
Eigen::Vector3d SyntheticLaserBeam(const SyntheticLaserOptions& o, int row, int col);
// Person boxes at time t_s (world; axis-aligned, standing on the floor of the scene).
std::vector<SyntheticBox> SyntheticPeople(const SyntheticScene& scene, const SyntheticLaserOptions& o, double t_s);

// One scan: rows() x cols() points in scanner order (line_length = cols()), sensor frame.
LaserScan RenderSyntheticLaserScan(const SyntheticScene& scene, const Rigid3d& world_from_sensor,
                                   const SyntheticLaserOptions& o, int frame_index, double t_s);
// The same with further obstacles per scan line (world boxes, e.g. people standing at chosen spots
// or walking while the lines are scanned), besides the options' people. Called concurrently for
// different rows: it must be thread safe.
using SyntheticLaserObstacles = std::function<std::vector<SyntheticBox>(int row)>;
LaserScan RenderSyntheticLaserScan(const SyntheticScene& scene, const Rigid3d& world_from_sensor,
                                   const SyntheticLaserOptions& o, int frame_index, double t_s,
                                   const SyntheticLaserObstacles& obstacles);

// Renders a session (the synthetic options' scene and trajectory) as a uos folder: scanNNN.3d and
// scanNNN.frames (the exact world_from_sensor), read back by OpenUosFolder with ground truth.
void WriteSyntheticLaserFolder(const SyntheticOptions& scene_opts, const SyntheticLaserOptions& o,
                               const std::string& dir);
// A job session with source: synthetic_laser: its `synthetic:` (scene, trajectory) and
// `synthetic_laser:` (sensor) options bound and checked (ConfigError naming
// sessions.<name>.synthetic_laser.<key>), as YAML text, and the uos folder at session.path rendered
// unless one rendered from the same options is there (marker synthetic_laser.yaml, written last).
// Returns true when it rendered.
SyntheticLaserOptions SyntheticLaserOptionsFromSession(const JobSpec& job, const SessionSpec& session);
std::string ResolvedSyntheticLaserYaml(const JobSpec& job, const SessionSpec& session);
bool EnsureSyntheticLaserFolder(const JobSpec& job, const SessionSpec& session);
constexpr int kSyntheticLaserRevision = 1;

// The inverse of UosMatrixToRigid: our pose as a slam6d 4x4 (cm, left-handed).
Eigen::Matrix4d RigidToUosMatrix(const Rigid3d& t);

}  // namespace recon
