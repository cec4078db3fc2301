// The YAML job description (DESIGN.md "The contract"): four top-level keys
//
//   schema_version: 1
//   job:      {name, workspace, threads, seed}
//   sessions: [{name, source, path, optional, camera, depth_scale, frames: {first, last, stride}, synthetic,
//               laser, synthetic_laser}]
//   stages:   {<stage name>: {...stage options...}}
//
// LoadJob checks the top level, `job` and `sessions` (types, ranges, unknown keys with the
// closest known key, duplicate or escaping session names, missing paths) and keeps each stage's
// section as YAML, to be bound by that stage's own options (pipeline/driver/job_runner.h LoadCheckedJob validates them
// all before anything runs). Relative paths resolve against the job file's folder. Overrides
// `--set a.b.c=value` are applied to the YAML before any checking, so they get the same errors
// (reported against "--set").
#pragma once

#include <yaml-cpp/yaml.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/camera.h"
#include "pipeline/core/sensor.h"

namespace recon {

constexpr int kJobSchemaVersion = 1;

// Cluster submission (`recon run --executor slurm`, pipeline/driver/slurm_executor.h). Read only
// by the submitting command; no stage reads them, so they never change an artifact.
struct SlurmOptions {
  std::string partition;   // sbatch --partition; "" = the cluster's default
  std::string account;     // sbatch --account; ""  = the user's default
  std::string time;        // sbatch --time per array task (e.g. "02:00:00"); "" = the partition's default
  std::string qos;         // sbatch --qos; "" = default
  int cpus_per_task = 0;   // 0 = job.threads (1 when that is 0: a node's core count is unknown at submission)
  int mem_mb = 0;          // MB per array task; 0 = the per-stage estimate of the executor
  int items_per_task = 0;  // items (frames, pairs) per array task of a stage with item ranges; 0 = no chunks
};
template <class V> void Visit(V& v, SlurmOptions& o) {
  v("partition", o.partition, "", "sbatch --partition; empty = the cluster's default");
  v("account", o.account, "", "sbatch --account; empty = the user's default");
  v("time", o.time, "", "sbatch --time of each array task, e.g. 02:00:00; empty = the partition's default");
  v("qos", o.qos, "", "sbatch --qos; empty = default");
  v("cpus_per_task", o.cpus_per_task, "CPUs", "sbatch --cpus-per-task; 0 = job.threads (1 when that is 0)", Min(0));
  v("mem_mb", o.mem_mb, "MB", "sbatch --mem of each array task; 0 = a per-stage estimate", Min(0));
  v("items_per_task", o.items_per_task, "items",
    "chunks: stages with item ranges (cache_features, filter_correspondences) run as one array task per this many "
    "frames or pairs plus a merge task per session; 0 = one task per session",
    Min(0));
}

struct JobOptions {
  std::string name = "job";             // label in reports
  std::string workspace = "workspace";  // output root; relative to the job file's folder
  int threads = 0;                      // OpenMP threads for every stage, 0 = all cores
  int64_t seed = 42;                    // seed of every random generator (mixed with item ids)
  int depth_cache_mb = 1024;            // MB, decoded depth kept between the stages of a run (io/depth_cache.h)
  int sessions_at_once = 0;             // sessions run side by side, sharing `threads`; 0 = auto (driver/job_runner.h)
  int memory_budget_mb = 0;             // MB per large structure (core/memory_budget.h); 0 = 75 % of RAM
  SlurmOptions slurm;                   // only for --executor slurm
};
template <class V> void Visit(V& v, JobOptions& o) {
  v("name", o.name, "", "job label used in reports");
  v("workspace", o.workspace, "path", "output root, one folder per session; relative to the job file");
  v("threads", o.threads, "threads", "OpenMP threads per stage, 0 = all cores", Min(0));
  v("seed", o.seed, "", "seed of every random generator, mixed with frame/pair ids");
  v("depth_cache_mb", o.depth_cache_mb, "MB",
    "decoded depth images kept in memory between the stages of one run (results unchanged; 0 = off)", Min(0));
  v("sessions_at_once", o.sessions_at_once, "sessions",
    "sessions run side by side within the job.threads budget (results unchanged); 0 = auto: as many as there are "
    "threads and sessions, 1 = one after another",
    Min(0));
  v("memory_budget_mb", o.memory_budget_mb, "MB",
    "largest allocation a stage may make (decoded image, laser cloud, voxel map, TSDF, bundle adjustment), "
    "checked against its estimate before allocating; side-by-side sessions share it; 0 = 75 % of the machine's "
    "memory (MemTotal or the cgroup limit)",
    Min(0));
  v.Section("slurm", o.slurm, "cluster submission with recon run --executor slurm (no artifact depends on it)");
}

// Camera of a session: "from_source" (default) or explicit values. depth_registration says whether the
// depth images are already in the colour camera ("none", the default) or must be registered into it with
// the colour_from_depth extrinsic the calibrate_extrinsics stage estimates ("estimated"; 7-Scenes).
struct CameraSpec {
  bool from_source = true;
  Intrinsics intrinsics;
  std::string depth_registration = "none";  // none | estimated
};

// The sensor (core/sensor.h), per session: capture timing and keypoint point noise.
template <class V> void Visit(V& v, SensorTiming& o) {
  v("colour_readout_s", o.colour_readout_s, "s", "rolling-shutter readout time of the colour image (0 = global)",
    Min(0));
  v("depth_readout_s", o.depth_readout_s, "s", "rolling-shutter readout time of the depth image (0 = global)", Min(0));
}
template <class V> void Visit(V& v, PointNoiseModel& o) {
  v("pixel_sigma_px", o.pixel_sigma_px, "px", "keypoint position noise", Positive());
  v("depth_sigma_coeff_per_m", o.depth_sigma_coeff_per_m, "1/m", "depth noise sigma = coeff * z^2", Min(0));
  v("depth_sigma_min_m", o.depth_sigma_min_m, "m", "floor of the depth noise sigma", Positive());
}

struct FrameRangeOptions {
  int first = 0;   // first listed frame to use (0-based index in the source's list)
  int last = -1;   // last listed frame to use, inclusive; -1 = until the end
  int stride = 1;  // keep every stride-th frame of [first, last]
};
template <class V> void Visit(V& v, FrameRangeOptions& o) {
  v("first", o.first, "frames", "first frame of the source listing to use (0-based)", Min(0));
  v("last", o.last, "frames", "last frame to use, inclusive; -1 = until the end", Min(-1));
  v("stride", o.stride, "frames", "keep every stride-th frame of [first, last]", Min(1));
}

// What a session's folder holds. Laser sources (sources/laser_scan.h): uos (alias uos_scans: slam6d
// .3d scans), clouds (.pcd/.ply/.xyz/.txt/.bin), points (feature-point images), synthetic_laser
// (rendered by sources/synthetic_laser.h into a uos folder). camera_lidar: images/ + clouds/ of a camera +
// range-sensor rig (sources/camera_lidar.h), calibrated by the calibrate_extrinsics stage.
enum class SourceType {
  kTum,
  kSevenScenes,
  kOpen3d,
  kSynthetic,
  kUos,
  kClouds,
  kPoints,
  kSyntheticLaser,
  kCameraLidar
};
const char* SourceName(SourceType t);  // the job's spelling ("uos" for both uos and uos_scans)
bool IsLaserSource(SourceType t);      // uos, clouds, points, synthetic_laser
bool IsRenderedSource(SourceType t);   // synthetic, synthetic_laser: rendered into path by the pipeline

// Range image of a laser session's scans (sources/range_image.h has the layouts and the pixel
// geometry): the session's `laser:` block.
struct LaserImageOptions {
  std::string layout = "organised";  // organised | rings | spherical
  int line_length = 0;               // organised, scanner order: points per row; 0 = the scan's (uos header)
  int ring_count = 0;                // rings: rows; 0 = the beams found in the scan
  int azimuth_bins = 0;              // rings, spherical: columns; 0 = 360 / resolution_deg
  int elevation_bins = 0;            // spherical: rows; 0 = elevation span / resolution_deg
  double resolution_deg = 0.2;       // rings, spherical: bin size when the bin counts are 0, deg
  double elevation_min_deg = -30;    // spherical: elevation of the bottom image edge, deg
  double elevation_max_deg = 30;     // spherical: elevation of the top image edge, deg
  double min_range_m = 0;            // points nearer are invalid, m
  double max_range_m = 0;            // points farther are invalid, m; 0 = no limit
  // Cross-field checks; throws ConfigError naming "<prefix><field>".
  void Check(const std::string& prefix = "laser.") const;
};
template <class V> void Visit(V& v, LaserImageOptions& o) {
  v("layout", o.layout, "", "range image layout: organised, rings (multi-beam) or spherical (unorganised)",
    OneOf({"organised", "rings", "spherical"}));
  v("line_length", o.line_length, "points", "organised scanner order: points per scan line (0 = from the file)",
    Min(0));
  v("ring_count", o.ring_count, "rows", "rings: beams (0 = as found in the scan)", Min(0));
  v("azimuth_bins", o.azimuth_bins, "columns", "rings, spherical: azimuth bins (0 = 360 / resolution_deg)", Min(0));
  v("elevation_bins", o.elevation_bins, "rows", "spherical: elevation bins (0 = span / resolution_deg)", Min(0));
  v("resolution_deg", o.resolution_deg, "deg", "rings, spherical: bin size when a bin count is 0", Range(0.01, 10));
  v("elevation_min_deg", o.elevation_min_deg, "deg", "spherical: elevation at the bottom edge", Range(-90, 90));
  v("elevation_max_deg", o.elevation_max_deg, "deg", "spherical: elevation at the top edge", Range(-90, 90));
  v("min_range_m", o.min_range_m, "m", "nearer points are invalid", Min(0));
  v("max_range_m", o.max_range_m, "m", "farther points are invalid (0 = no limit)", Min(0));
}

struct SessionSpec {
  std::string name;  // folder name under the workspace: [A-Za-z0-9_.-], no "..", no "/"
  SourceType source = SourceType::kTum;
  std::string
      path;  // absolute; synthetic(_laser): where the rendered folder goes (default <workspace>/<name>/00_source)
  bool optional = false;  // when true and path is missing, the session is skipped (with a note)
  CameraSpec camera;
  double depth_scale = 0;  // raw depth units per metre; 0 = the source's (TUM 5000, 7-Scenes 1000)
  FrameRangeOptions frames;
  SensorTiming sensor_timing;             // rolling-shutter readout times (default: global shutter)
  PointNoiseModel sensor_noise;           // noise of a keypoint's 3-D point (default: Kinect, Khoshelham 2012)
  YAML::Node synthetic;                   // options of the synthetic source (bound by sources/synthetic)
  LaserImageOptions laser;                // laser sources: the range image layout
  YAML::Node synthetic_laser;             // synthetic_laser: the sensor (bound by sources/synthetic_laser)
  std::vector<double> camera_from_lidar;  // camera_lidar: initial extrinsic, row-major 4x4 (16) or empty
  std::string calibration_file;           // camera_lidar: KITTI calib / PJLab calib.txt (absolute) or empty
  int line = 0;                           // line of the session in the job file
};

struct JobSpec {
  int schema_version = kJobSchemaVersion;
  JobOptions job;
  std::vector<SessionSpec> sessions;          // sessions to run (optional ones whose folder is missing left out)
  std::vector<std::string> skipped_sessions;  // "name (path not found)" of those left out
  std::map<std::string, YAML::Node> stages;   // stage name -> its section (may be absent)
  std::string file;                           // job file path as given
  std::string dir;                            // absolute folder of the job file
  YAML::Node root;                            // the job after --set overrides

  const SessionSpec* FindSession(const std::string& name) const;
  std::string SessionDir(const SessionSpec& s) const;  // <workspace>/<session>
  // The stage's section; a null node when the job has none (all defaults).
  YAML::Node StageNode(const std::string& stage) const;
};

// known_stages: names accepted under `stages:` (others are errors naming the closest).
JobSpec LoadJob(const std::string& path, const std::vector<std::string>& overrides,
                const std::vector<std::string>& known_stages);
// Same, from text (file used for messages and to resolve relative paths).
JobSpec LoadJobFromString(const std::string& text, const std::string& file, const std::vector<std::string>& overrides,
                          const std::vector<std::string>& known_stages);

// A ConfigError about a key that a --set override gave is rethrown against that --set (file
// "--set key=value", no line): the line in the job file would point at the wrong place. Returns
// when no override matches.
void RethrowAgainstOverride(const ConfigError& e, const std::vector<std::string>& overrides);

// Thread counts (job.threads, --threads) above this multiple of the cores are refused: OpenMP
// runtimes crash or abort on tens of thousands of threads, and nothing gains from them.
constexpr int kMaxThreadsPerCore = 8;
void CheckThreads(int threads, const std::string& key, const std::string& file = "", int line = 0);

// Throws ConfigError naming both lines when a map in the tree repeats a key (yaml-cpp would keep
// the first silently). path: key path of n ("" for the root).
void CheckDuplicateKeys(const YAML::Node& n, const std::string& path, const std::string& file);

// Applies one "a.b.c=value" override to a YAML tree (value parsed as YAML). Sessions are
// addressed by name: "sessions.<name>.key=value". Throws ConfigError naming "--set".
void ApplyOverride(YAML::Node* root, const std::string& assignment);

// Emits the job's top part (schema_version, job, sessions) resolved, as a YAML map body.
void EmitJobHead(YAML::Emitter* e, const JobSpec& job);

}  // namespace recon
