// Accuracy of map fusion on synthetic sessions with exact poses and Kinect-like noise.
//
// For each preset (near 0.8 m, middle 1.5 m, far 2.5 m camera-to-wall) a noisy "trail" session is
// written as a TUM folder (<out>/<preset>/tum), read back like any recording (16-bit PNG depth,
// groundtruth.txt poses) and fused at 1 cm voxels by
//   voxel    VoxelMap (fused points)            tsdf   TsdfVolume (mesh vertices)
//   opencv   OpenCV 4.6 rgbd HashTSDF, same voxel size and truncation (surface points), only when
//            built with RECON_BENCH_OPENCV_RGBD and linked with opencv_rgbd.
// Metrics against the true scene (SyntheticScene::DistanceToSurface):
//   accuracy     distance of each output point to the nearest true surface: mean, median, p95 (mm)
//   completeness distance of true surface samples (noise-free renders of every 5th frame, every
//                4th pixel) to the nearest output point, capped at 5 cm: mean (mm) and the
//                fraction within 1 cm
//   chamfer      (accuracy mean + completeness mean) / 2
// Outputs per preset: ours_points.ply, ours_mesh.ply, metrics.json (our rows). The Open3D peer
// (benchmarks/peers/open3d_tsdf.py) integrates the same TUM folders and scores its result with
//   fusion_accuracy --score <vertices.ply> --preset <p> [--frames N] [--out DIR]
// which prints one metrics row (the same code as ours).
//
// --breakdown adds, per method, rows by range (distance of the point to the nearest camera centre
// of the trajectory, 0.5 m bins): point count, accuracy mean (mm) and the mean signed distance
// (mm; > 0 behind the true surface as seen from that camera, < 0 in front of it), which separates
// a bias (a surface shifted along the rays) from spread (noise left in the points).
//
// Usage: fusion_accuracy [--out DIR] [--frames N] [--presets near,middle,far] [--threads N]
//                        [--projection-radius M]   (VoxelFusionOptions::surface_projection_radius_m)
//                        [--breakdown]
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/fusion/tsdf.h"
#include "pipeline/fusion/voxel_map.h"
#include "pipeline/io/ply.h"
#include "pipeline/sources/frame_source.h"
#include "pipeline/sources/synthetic.h"

#if defined(RECON_BENCH_OPENCV_RGBD)
#include <opencv2/rgbd/volume.hpp>
#endif

namespace recon {
namespace {

namespace fs = std::filesystem;

struct Metrics {
  std::string method;
  size_t points = 0;
  double acc_mean_mm = 0, acc_median_mm = 0, acc_p95_mm = 0;
  double comp_mean_mm = 0, comp_within_1cm = 0;
  double chamfer_mm = 0;
  double seconds = 0;
};

SyntheticOptions SessionOptions(const std::string& preset, int frames) {
  SyntheticOptions o;
  o.preset = preset;
  o.trajectory = "trail";
  o.num_frames = frames;
  o.noise.enabled = true;
  o.seed = 7;
  return o;
}

// Nearest-neighbour distance by a hash grid of cell `cell_m`, searching the 3x3x3 cells around
// the query (exact for distances below cell_m; capped at cell_m beyond).
class NearestGrid {
 public:
  NearestGrid(const std::vector<Eigen::Vector3f>& pts, double cell_m) : pts_(pts), inv_(1.0 / cell_m), cell_(cell_m) {
    for (size_t i = 0; i < pts.size(); ++i) cells_[Key(Cell(pts[i]))].push_back(static_cast<uint32_t>(i));
  }
  double Distance(const Eigen::Vector3f& q) const {
    const auto c = Cell(q);
    double best2 = cell_ * cell_;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = cells_.find(Key({c[0] + dx, c[1] + dy, c[2] + dz}));
          if (it == cells_.end()) continue;
          for (uint32_t i : it->second) best2 = std::min(best2, double((pts_[i] - q).squaredNorm()));
        }
    return std::sqrt(best2);
  }

 private:
  std::array<int64_t, 3> Cell(const Eigen::Vector3f& p) const {
    return {static_cast<int64_t>(std::floor(p.x() * inv_)), static_cast<int64_t>(std::floor(p.y() * inv_)),
            static_cast<int64_t>(std::floor(p.z() * inv_))};
  }
  static uint64_t Key(const std::array<int64_t, 3>& c) {
    return (uint64_t(c[0] + (1 << 20)) & 0x1FFFFF) | ((uint64_t(c[1] + (1 << 20)) & 0x1FFFFF) << 21) |
           ((uint64_t(c[2] + (1 << 20)) & 0x1FFFFF) << 42);
  }
  const std::vector<Eigen::Vector3f>& pts_;
  double inv_, cell_;
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
};

struct Truth {
  std::unique_ptr<SyntheticSession> session;  // noise-free twin of the benchmark session
  std::vector<Eigen::Vector3f> samples;       // true surface points seen by the trajectory
};

Truth MakeTruth(const std::string& preset, int frames) {
  SyntheticOptions o = SessionOptions(preset, frames);
  o.noise.enabled = false;
  Truth t;
  t.session = std::make_unique<SyntheticSession>(o);
  const Intrinsics& K = o.intrinsics;
  for (int i = 0; i < frames; i += 5) {
    cv::Mat color, depth;
    t.session->RenderFrame(i, &color, &depth);
    const Rigid3d& pose = t.session->trajectory()[i];
    for (int v = 0; v < K.height; v += 4)
      for (int u = 0; u < K.width; u += 4) {
        const float z = depth.at<float>(v, u);
        if (z > 0.3f && z < 4.0f) t.samples.push_back((pose * K.Backproject(u, v, z)).cast<float>());
      }
  }
  return t;
}

bool g_breakdown = false;

// The --breakdown rows of one method (see the header).
void PrintBreakdown(const std::string& preset, const std::string& method, const std::vector<Eigen::Vector3f>& pts,
                    const std::vector<double>& dist, const Truth& truth) {
  constexpr double kBin = 0.5;
  constexpr int kBins = 10;
  std::vector<double> range(pts.size()), sign(pts.size());
  const auto& cams = truth.session->trajectory();
#pragma omp parallel for schedule(static)
  for (long i = 0; i < static_cast<long>(pts.size()); ++i) {
    const Eigen::Vector3d p = pts[i].cast<double>();
    const Rigid3d* best = &cams[0];
    for (const Rigid3d& c : cams)
      if ((c.translation - p).squaredNorm() < (best->translation - p).squaredNorm()) best = &c;
    const Eigen::Vector3d d = p - best->translation;
    range[i] = d.norm();
    SyntheticRayHit hit;
    // Behind when the ray from the camera meets a surface before the point.
    sign[i] = truth.session->scene().Intersect(best->translation, d, 1.0, &hit) ? 1.0 : -1.0;
  }
  std::vector<size_t> n(kBins, 0);
  std::vector<double> sum(kBins, 0), ssum(kBins, 0);
  for (size_t i = 0; i < pts.size(); ++i) {
    const int b = std::min(kBins - 1, static_cast<int>(range[i] / kBin));
    ++n[b];
    sum[b] += dist[i];
    ssum[b] += sign[i] * dist[i];
  }
  for (int b = 0; b < kBins; ++b)
    if (n[b])
      std::printf("%-7s %-8s range %.1f-%.1f m: %8zu points, acc_mean %6.2f mm, signed mean %+6.2f mm\n",
                  preset.c_str(), method.c_str(), b * kBin, (b + 1) * kBin, n[b], 1000.0 * sum[b] / n[b],
                  1000.0 * ssum[b] / n[b]);
  std::fflush(stdout);
}

Metrics Score(const std::string& method, const std::vector<Eigen::Vector3f>& pts, const Truth& truth,
              const std::string& preset = "") {
  Metrics m;
  m.method = method;
  m.points = pts.size();
  if (pts.empty()) return m;
  std::vector<double> d(pts.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < static_cast<long>(pts.size()); ++i)
    d[i] = truth.session->scene().DistanceToSurface(pts[i].cast<double>());
  double s = 0;
  for (double x : d) s += x;
  m.acc_mean_mm = 1000.0 * s / d.size();
  if (g_breakdown) PrintBreakdown(preset, method, pts, d, truth);
  std::sort(d.begin(), d.end());
  m.acc_median_mm = 1000.0 * d[d.size() / 2];
  m.acc_p95_mm = 1000.0 * d[std::min(d.size() - 1, d.size() * 95 / 100)];
  const NearestGrid grid(pts, 0.05);
  std::vector<double> c(truth.samples.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < static_cast<long>(c.size()); ++i) c[i] = grid.Distance(truth.samples[i]);
  double cs = 0;
  size_t within = 0;
  for (double x : c) {
    cs += x;
    within += x <= 0.01;
  }
  m.comp_mean_mm = 1000.0 * cs / c.size();
  m.comp_within_1cm = double(within) / c.size();
  m.chamfer_mm = 0.5 * (m.acc_mean_mm + m.comp_mean_mm);
  return m;
}

void PrintHeader() {
  std::printf("%-7s %-8s %9s %9s %9s %9s %9s %8s %9s %8s\n", "preset", "method", "points", "acc_mean", "acc_med",
              "acc_p95", "comp_mean", "comp<1cm", "chamfer", "time_s");
}
void PrintRow(const std::string& preset, const Metrics& m) {
  std::printf("%-7s %-8s %9zu %9.2f %9.2f %9.2f %9.2f %8.3f %9.2f %8.2f\n", preset.c_str(), m.method.c_str(), m.points,
              m.acc_mean_mm, m.acc_median_mm, m.acc_p95_mm, m.comp_mean_mm, m.comp_within_1cm, m.chamfer_mm, m.seconds);
  std::fflush(stdout);
}
std::string Json(const std::string& preset, const Metrics& m) {
  std::ostringstream s;
  s << "{\"preset\": \"" << preset << "\", \"method\": \"" << m.method << "\", \"points\": " << m.points
    << ", \"acc_mean_mm\": " << m.acc_mean_mm << ", \"acc_median_mm\": " << m.acc_median_mm
    << ", \"acc_p95_mm\": " << m.acc_p95_mm << ", \"comp_mean_mm\": " << m.comp_mean_mm
    << ", \"comp_within_1cm\": " << m.comp_within_1cm << ", \"chamfer_mm\": " << m.chamfer_mm
    << ", \"seconds\": " << m.seconds << "}";
  return s.str();
}

double Since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double g_projection_radius_m = VoxelFusionOptions{}.surface_projection_radius_m;

int RunPreset(const std::string& preset, int frames, const fs::path& out) {
  const fs::path dir = out / preset;
  fs::create_directories(dir);
  const SyntheticOptions opts = SessionOptions(preset, frames);
  WriteSyntheticTumFolder(opts, (dir / "tum").string());
  const SessionSource src = OpenTumFolder((dir / "tum").string());
  if (!src.has_ground_truth || !src.intrinsics)
    throw InputError((dir / "tum").string(), "no ground truth or intrinsics");
  const Intrinsics K = *src.intrinsics;
  std::vector<cv::Mat> colors(src.frames.size()), depths(src.frames.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (long i = 0; i < static_cast<long>(src.frames.size()); ++i) {
    colors[i] = LoadColor(src.frames[i].color_path);
    depths[i] = LoadDepthMetres(src.frames[i].depth_path, src.depth_scale);
  }
  const Truth truth = MakeTruth(preset, frames);
  std::vector<Metrics> rows;

  auto t0 = std::chrono::steady_clock::now();
  VoxelFusionOptions vopt;
  vopt.surface_projection_radius_m = g_projection_radius_m;
  VoxelMap map(vopt);
  for (size_t i = 0; i < src.frames.size(); ++i) map.Integrate(colors[i], depths[i], K, *src.frames[i].world_from_cam);
  const PointCloud cloud = map.ExtractPoints();
  rows.push_back(Score("voxel", cloud.points, truth, preset));
  rows.back().seconds = Since(t0);
  WritePly((dir / "ours_points.ply").string(), cloud, "fusion_accuracy voxel map, preset " + preset);

  t0 = std::chrono::steady_clock::now();
  TsdfVolume vol;
  for (size_t i = 0; i < src.frames.size(); ++i) vol.Integrate(colors[i], depths[i], K, *src.frames[i].world_from_cam);
  const TriangleMesh mesh = vol.ExtractMesh();
  rows.push_back(Score("tsdf", mesh.vertices, truth, preset));
  rows.back().seconds = Since(t0);
  WritePly((dir / "ours_mesh.ply").string(), mesh, "fusion_accuracy tsdf mesh, preset " + preset);

#if defined(RECON_BENCH_OPENCV_RGBD)
  {
    t0 = std::chrono::steady_clock::now();
    const TsdfOptions ours;
    cv::Ptr<cv::kinfu::VolumeParams> p = cv::kinfu::VolumeParams::defaultParams(cv::kinfu::VolumeType::HASHTSDF);
    cv::Ptr<cv::kinfu::Volume> cvol =
        cv::kinfu::makeVolume(cv::kinfu::VolumeType::HASHTSDF, static_cast<float>(ours.voxel_size_m), p->pose.matrix,
                              p->raycastStepFactor, static_cast<float>(ours.truncation_m), p->maxWeight,
                              static_cast<float>(ours.depth_filter.max_depth_m), p->resolution);
    const cv::kinfu::Intr intr(static_cast<float>(K.fx), static_cast<float>(K.fy), static_cast<float>(K.cx),
                               static_cast<float>(K.cy));
    for (size_t i = 0; i < src.frames.size(); ++i) {
      const Eigen::Matrix4d m = src.frames[i].world_from_cam->ToMatrix();
      cv::Matx44f pose;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) pose(r, c) = static_cast<float>(m(r, c));
      cvol->integrate(depths[i], 1.0f, pose, intr, static_cast<int>(i));
    }
    // fetchPointsNormals returns voxel positions (1 cm grid), so the surface is taken from
    // ray casts at every 5th frame pose instead (every 2nd pixel), as KinectFusion renders it.
    std::vector<Eigen::Vector3f> v;
    for (size_t i = 0; i < src.frames.size(); i += 5) {
      const Rigid3d& wc = *src.frames[i].world_from_cam;
      const Eigen::Matrix4d m = wc.ToMatrix();
      cv::Matx44f pose;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) pose(r, c) = static_cast<float>(m(r, c));
      cv::Mat pts, nrm;
      cvol->raycast(pose, intr, cv::Size(K.width, K.height), pts, nrm);
      for (int y = 0; y < pts.rows; y += 2)
        for (int x = 0; x < pts.cols; x += 2) {
          const cv::Vec4f q = pts.at<cv::Vec4f>(y, x);
          if (!(q[2] > 0) || !std::isfinite(q[0])) continue;
          v.push_back((wc * Eigen::Vector3d(q[0], q[1], q[2])).cast<float>());  // camera -> world
        }
    }
    rows.push_back(Score("opencv", v, truth, preset));
    PointCloud pc;
    pc.points = v;
    WritePly((dir / "opencv_points.ply").string(), pc, "OpenCV HashTSDF surface points, preset " + preset);
    rows.back().seconds = Since(t0);
  }
#endif

  std::ofstream js(dir / "metrics.json");
  js << "[\n";
  for (size_t i = 0; i < rows.size(); ++i) {
    PrintRow(preset, rows[i]);
    js << "  " << Json(preset, rows[i]) << (i + 1 < rows.size() ? ",\n" : "\n");
  }
  js << "]\n";
  return 0;
}

int Main(int argc, char** argv) {
  fs::path out = fs::temp_directory_path() / "fusion_accuracy";
  int frames = 60;
  std::vector<std::string> presets = {"near", "middle", "far"};
  std::string score_ply, score_method = "peer";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw ConfigError("missing value after " + a);
      return argv[++i];
    };
    if (a == "--out")
      out = next();
    else if (a == "--frames")
      frames = std::stoi(next());
    else if (a == "--threads")
      omp_set_num_threads(std::stoi(next()));
    else if (a == "--presets") {
      presets.clear();
      std::stringstream ss(next());
      std::string p;
      while (std::getline(ss, p, ',')) presets.push_back(p);
    } else if (a == "--score")
      score_ply = next();
    else if (a == "--projection-radius")
      g_projection_radius_m = std::stod(next());
    else if (a == "--method")
      score_method = next();
    else if (a == "--breakdown")
      g_breakdown = true;
    else if (a == "--preset")
      presets = {next()};
    else
      throw ConfigError("unknown argument '" + a + "'");
  }
  PrintHeader();
  if (!score_ply.empty()) {
    if (presets.size() != 1) throw ConfigError("--score needs exactly one --preset");
    const Truth truth = MakeTruth(presets[0], frames);
    PrintRow(presets[0], Score(score_method, ReadPlyPointCloud(score_ply).points, truth, presets[0]));
    return 0;
  }
  for (const auto& p : presets) RunPreset(p, frames, out);
  return 0;
}

}  // namespace
}  // namespace recon

int main(int argc, char** argv) {
  try {
    return recon::Main(argc, argv);
  } catch (const recon::ReconError& e) {
    std::fprintf(stderr, "fusion_accuracy: %s\n", e.what());
    return e.exit_code();
  }
}
