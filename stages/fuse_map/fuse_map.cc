#include "stages/fuse_map/fuse_map.h"

#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/core/ordered_prefetch.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/ply.h"
#include "pipeline/io/tum_trajectory.h"

namespace recon {
namespace {

constexpr const char* kStage = "fuse_map";
constexpr const char* kFramesDir = "10_frames";

struct PoseSource {
  std::string folder, stage, file;
};

PoseSource PoseSourceOf(const std::string& poses) {
  if (poses == "refined") return {"50_refined", "refine_bundle", "trajectory.tum"};
  if (poses == "odometry") return {"40_pairwise", "align_pairs", "trajectory.tum"};
  return {kFramesDir, "extract_frames", "reference.tum"};
}

std::string Rel(const PoseSource& s, const std::string& name) { return s.folder + "/" + name; }

StagePlan Plan(const StageContext& ctx) {
  StagePlan p;
  const FuseMapOptions o = FuseMapOptionsFromJob(*ctx.job);
  p.config_hash = ConfigHash(kStage, OptionsToYaml(o), *ctx.session);
  return p;
}

// The frames, and the stage whose trajectory stages.fuse_map.poses names (none for the reference).
std::vector<UpstreamInput> Upstream(const JobSpec& job) {
  const FuseMapOptions o = FuseMapOptionsFromJob(job);
  std::vector<UpstreamInput> up = {{StageId::kExtractFrames, "frames"}};
  const std::optional<StageId> poses = FindStageId(PoseSourceOf(o.poses).stage);
  if (poses && *poses != StageId::kExtractFrames) {
    std::string hint = " (stages.fuse_map.poses is '" + o.poses + "', which reads its trajectory.tum)";
    if (*poses == StageId::kRefineBundle)
      hint += ", or fuse the odometry: --set stages.fuse_map.poses=odometry (or --poses odometry)";
    up.push_back({*poses, "poses", hint});
  }
  return up;
}

// The chosen trajectory, only as listed (with its SHA-256) in its stage's manifest.
std::vector<StampedPose> ReadPoses(const StageContext& ctx, const FuseMapOptions& o, std::string* path_out) {
  const PoseSource src = PoseSourceOf(o.poses);
  const std::string dir = JoinPath(ctx.session_dir, src.folder);
  const std::string path = JoinPath(dir, src.file);
  *path_out = path;
  const Manifest m = ReadManifest(dir);
  const auto it = m.outputs.find(src.file);
  if (it == m.outputs.end())
    throw InputError(path, std::string("not listed in ") + Rel(src, kManifestName) + " outputs" +
                               (o.poses == "reference" ? " (the source has no ground-truth poses; use poses: odometry)"
                                                       : " (a file left by an older run is not used; rerun " + src.stage + ")"));
  if (!FileExists(path)) throw InputError(path, "missing (listed in " + Rel(src, kManifestName) + "; rerun " + src.stage + ")");
  if (Sha256File(path) != it->second)
    throw InputError(path, "content differs from the SHA-256 in " + Rel(src, kManifestName) +
                               " (changed after the stage ran; rerun " + src.stage + ")");
  std::vector<StampedPose> poses = ReadTumTrajectory(path);
  if (poses.empty()) throw InputError(path, "holds no pose");
  return poses;
}

struct PosedFrame {
  const FrameEntry* entry = nullptr;
  Rigid3d world_from_cam;
};

// Nearest pose in time within max_dt_s for every usable frame; the rest is counted.
std::vector<PosedFrame> MatchPoses(const std::vector<const FrameEntry*>& frames, std::vector<StampedPose> poses,
                                   double max_dt_s, int64_t* without_pose) {
  std::stable_sort(poses.begin(), poses.end(),
                   [](const StampedPose& a, const StampedPose& b) { return a.timestamp_s < b.timestamp_s; });
  std::vector<PosedFrame> out;
  *without_pose = 0;
  for (const FrameEntry* e : frames) {
    const double t = static_cast<double>(e->timestamp_ns) * 1e-9;
    auto it = std::lower_bound(poses.begin(), poses.end(), t,
                               [](const StampedPose& p, double s) { return p.timestamp_s < s; });
    const StampedPose* best = nullptr;
    if (it != poses.end()) best = &*it;
    if (it != poses.begin() && (!best || t - std::prev(it)->timestamp_s <= best->timestamp_s - t)) best = &*std::prev(it);
    if (best && std::abs(best->timestamp_s - t) <= max_dt_s) {
      out.push_back({e, best->world_from_cam});
    } else {
      ++*without_pose;
    }
  }
  return out;
}

int64_t PeakRssBytes() {
  struct rusage ru;
  if (getrusage(RUSAGE_SELF, &ru) != 0) return 0;
  return static_cast<int64_t>(ru.ru_maxrss) * 1024;  // Linux: KiB
}

std::string WritePng(const std::string& path, const cv::Mat& img) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", img, buf)) throw InputError(path, "cannot encode PNG");
  WriteFileAtomic(path, buf.data(), buf.size());
  return Sha256Hex(buf.data(), buf.size());
}

cv::Vec3b Bgr(const std::array<uint8_t, 3>& rgb) { return cv::Vec3b(rgb[2], rgb[1], rgb[0]); }

// Orthographic view from above: "up" is minus the mean camera y axis (cameras are held upright,
// whatever the world frame is); image right is the first camera's x axis in the ground plane.
cv::Mat RenderTop(const PointCloud& cloud, const std::vector<Rigid3d>& cams, double voxel_m, int max_px, double clip_m) {
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const Rigid3d& c : cams) up -= c.R().col(1);
  up = up.norm() > 1e-6 ? up.normalized() : Eigen::Vector3d(-cams[0].R().col(1));
  Eigen::Vector3d right = cams[0].R().col(0);
  right -= right.dot(up) * up;
  if (right.norm() < 1e-6) right = up.unitOrthogonal();
  right.normalize();
  const Eigen::Vector3d down = (-up).cross(right);
  double top = -std::numeric_limits<double>::infinity();
  for (const Rigid3d& c : cams) top = std::max(top, c.translation.dot(up));
  const double max_h = top + clip_m;
  double a0 = 1e300, a1 = -1e300, b0 = 1e300, b1 = -1e300;
  for (const Rigid3d& c : cams) {
    const double a = c.translation.dot(right), b = c.translation.dot(down);
    a0 = std::min(a0, a), a1 = std::max(a1, a), b0 = std::min(b0, b), b1 = std::max(b1, b);
  }
  for (const auto& p : cloud.points) {
    const Eigen::Vector3d q = p.cast<double>();
    if (q.dot(up) > max_h) continue;
    const double a = q.dot(right), b = q.dot(down);
    a0 = std::min(a0, a), a1 = std::max(a1, a), b0 = std::min(b0, b), b1 = std::max(b1, b);
  }
  const double px = std::max(voxel_m, std::max(a1 - a0, b1 - b0) / (max_px - 1));
  const int w = std::min(max_px, static_cast<int>((a1 - a0) / px) + 1);
  const int h = std::min(max_px, static_cast<int>((b1 - b0) / px) + 1);
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::Mat height(h, w, CV_32FC1, cv::Scalar(-std::numeric_limits<float>::infinity()));
  auto pixel = [&](const Eigen::Vector3d& q, int* u, int* v) {
    *u = std::clamp(static_cast<int>((q.dot(right) - a0) / px), 0, w - 1);
    *v = std::clamp(static_cast<int>((q.dot(down) - b0) / px), 0, h - 1);
  };
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d q = cloud.points[i].cast<double>();
    const double hh = q.dot(up);
    if (hh > max_h) continue;
    int u, v;
    pixel(q, &u, &v);
    if (hh > height.at<float>(v, u)) {
      height.at<float>(v, u) = static_cast<float>(hh);
      img.at<cv::Vec3b>(v, u) = cloud.colors_rgb.empty() ? cv::Vec3b(255, 255, 255) : Bgr(cloud.colors_rgb[i]);
    }
  }
  // The camera path on top, red.
  for (size_t i = 0; i < cams.size(); ++i) {
    int u, v;
    pixel(cams[i].translation, &u, &v);
    if (i > 0) {
      int u0, v0;
      pixel(cams[i - 1].translation, &u0, &v0);
      cv::line(img, {u0, v0}, {u, v}, cv::Scalar(0, 0, 255), 1, cv::LINE_8);
    }
    if (i == 0) cv::circle(img, {u, v}, 3, cv::Scalar(0, 0, 255), cv::FILLED, cv::LINE_8);
  }
  return img;
}

// The map through a pinhole camera: each point a square splat about one voxel wide, nearest wins;
// points whose normal faces away from the camera are culled.
cv::Mat RenderCamera(const PointCloud& cloud, const Intrinsics& K, const Rigid3d& world_from_cam, double voxel_m) {
  cv::Mat img(K.height, K.width, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::Mat zbuf(K.height, K.width, CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  const Rigid3d cam_from_world = world_from_cam.Inverse();
  const Eigen::Vector3d centre = world_from_cam.translation;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d pw = cloud.points[i].cast<double>();
    if (!cloud.normals.empty()) {
      const Eigen::Vector3d n = cloud.normals[i].cast<double>();
      if (n.squaredNorm() > 0 && n.dot(pw - centre) > 0) continue;
    }
    const Eigen::Vector3d pc = cam_from_world * pw;
    if (pc.z() < 0.05) continue;
    const double u = K.fx * pc.x() / pc.z() + K.cx, v = K.fy * pc.y() / pc.z() + K.cy;
    const int r = std::min(8, static_cast<int>(0.5 * voxel_m * K.fx / pc.z() + 0.5));
    const int ui = static_cast<int>(std::lround(u)), vi = static_cast<int>(std::lround(v));
    if (ui + r < 0 || vi + r < 0 || ui - r >= K.width || vi - r >= K.height) continue;
    const float z = static_cast<float>(pc.z());
    const cv::Vec3b c = cloud.colors_rgb.empty() ? cv::Vec3b(255, 255, 255) : Bgr(cloud.colors_rgb[i]);
    for (int y = std::max(0, vi - r); y <= std::min(K.height - 1, vi + r); ++y)
      for (int x = std::max(0, ui - r); x <= std::min(K.width - 1, ui + r); ++x)
        if (z < zbuf.at<float>(y, x)) {
          zbuf.at<float>(y, x) = z;
          img.at<cv::Vec3b>(y, x) = c;
        }
  }
  return img;
}

struct LoadedFrame {
  Frame frame;
  ItemFailure failure;  // reason empty when loaded
  double seconds = 0;
};

constexpr const char* kOutputs[] = {"map.ply", "mesh.ply", "stats.yaml", "preview_top.png", "preview_camera.png"};

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  const FuseMapOptions o = FuseMapOptionsFromJob(*ctx.job);
  // This stage's own files from an earlier run go first: a run that fails leaves no map behind
  // that could pass for current (nothing else in the folder is touched).
  for (const char* f : kOutputs) std::remove(JoinPath(ctx.stage_dir, f).c_str());
  const std::string frames_dir = JoinPath(ctx.session_dir, kFramesDir);
  const FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  std::string poses_path;
  const std::vector<StampedPose> poses = ReadPoses(ctx, o, &poses_path);
  const std::vector<const FrameEntry*> usable = index.OkFrames();
  int64_t without_pose = 0;
  const std::vector<PosedFrame> posed = MatchPoses(usable, poses, o.pose_max_dt_s, &without_pose);
  if (posed.empty())
    throw InputError(poses_path, "no frame of " + std::string(kFramesDir) + "/" + kFrameIndexName + " (" +
                                     std::to_string(usable.size()) + " usable) has a pose within pose_max_dt_s = " +
                                     std::to_string(o.pose_max_dt_s) + " s among its " + std::to_string(poses.size()) +
                                     " poses");

  VoxelMap voxels(o.VoxelOptions());
  std::unique_ptr<TsdfVolume> tsdf;
  if (o.mesh) tsdf = std::make_unique<TsdfVolume>(o.TsdfVolumeOptions());
  StageReport report;
  const int n = static_cast<int>(posed.size());
  // Frames are decoded ahead on threads - 1 background threads (OrderedPrefetch, a few frames
  // ahead) while the current one is integrated, always in frame order (the fusion library
  // parallelises inside a frame, on all threads); each frame is dropped once integrated. With one
  // thread, load and integrate alternate on it. (threads - 1 loaders: the decoders get the
  // cycles the integration leaves; more loaders measured no faster on 2 cores.)
  std::vector<Rigid3d> fused_poses;
  const FrameEntry* first_fused = nullptr;
  int64_t failed = 0, integrated_points = 0;
  double load_thread_s = 0, integrate_s = 0;
  Progress progress(std::string(kStage) + " " + ctx.session->name, n, "frames", ctx.quiet);
  const auto t_fuse = std::chrono::steady_clock::now();
  auto load = [&](int i) {
    const auto t0 = std::chrono::steady_clock::now();
    LoadedFrame s;
    try {
      s.frame = LoadExtractedFrame(frames_dir, index, *posed[i].entry);
    } catch (const InputError& e) {
      s.frame = Frame();
      s.failure = {static_cast<int64_t>(posed[i].entry->id), "unreadable_frame", e.what()};
    }
    s.seconds = SecondsSince(t0);
    return s;
  };
  const int loaders = ctx.threads > 1 ? ctx.threads - 1 : 0;
  std::unique_ptr<OrderedPrefetch<LoadedFrame>> prefetch;
  if (loaders > 0) prefetch = std::make_unique<OrderedPrefetch<LoadedFrame>>(n, loaders, 2 * loaders, load);
  for (int i = 0; i < n; ++i) {
    LoadedFrame s = prefetch ? prefetch->Take(i) : load(i);
    const PosedFrame& pf = posed[i];
    load_thread_s += s.seconds;
    if (s.failure.reason.empty()) {
      const auto t0 = std::chrono::steady_clock::now();
      try {
        const VoxelIntegrateStats st = voxels.Integrate(s.frame.color, s.frame.depth_m, s.frame.intrinsics, pf.world_from_cam);
        if (tsdf) tsdf->Integrate(s.frame.color, s.frame.depth_m, s.frame.intrinsics, pf.world_from_cam);
        integrated_points += static_cast<int64_t>(st.points_integrated);
        fused_poses.push_back(pf.world_from_cam);
        if (!first_fused) first_fused = pf.entry;
      } catch (const InputError& e) {
        s.failure = {static_cast<int64_t>(pf.entry->id), "bad_frame", e.what()};
      }
      integrate_s += SecondsSince(t0);
    }
    if (!s.failure.reason.empty()) {
      ++failed;
      report.failures.push_back(s.failure);
    }
    progress.Tick();
  }
  prefetch.reset();
  progress.Done();
  const double fuse_wall_s = SecondsSince(t_fuse);
  report.manifest.timings_s["fuse"] = fuse_wall_s;
  const int64_t fused = static_cast<int64_t>(fused_poses.size());

  std::ostringstream sum;
  sum << fused << " frames fused";
  if (without_pose) sum << " (" << without_pose << " without pose)";
  FailAboveFraction(failed, n, o.max_failed_fraction, "frames", &report);
  if (report.status == StageStatus::kFailed || fused == 0) {
    report.status = StageStatus::kFailed;
    report.summary = sum.str() + report.summary + (fused == 0 ? "; nothing fused, no map written" : "; no map written");
    return report;
  }

  const auto t_extract = std::chrono::steady_clock::now();
  const PointCloud cloud = voxels.ExtractPoints();
  TriangleMesh mesh;
  if (tsdf) mesh = tsdf->ExtractMesh();
  report.manifest.timings_s["extract"] = SecondsSince(t_extract);
  const size_t map_bytes = voxels.MemoryBytes(), tsdf_bytes = tsdf ? tsdf->MemoryBytes() : 0;

  const auto t_write = std::chrono::steady_clock::now();
  const std::string comment = "rgbd-recon fuse_map, session " + ctx.session->name + ", poses " + o.poses +
                              ", world frame of " + PoseSourceOf(o.poses).folder + "/" + PoseSourceOf(o.poses).file;
  const std::string map_path = JoinPath(ctx.stage_dir, "map.ply");
  WritePly(map_path, cloud, comment);
  report.manifest.outputs["map.ply"] = Sha256File(map_path);
  if (tsdf) {
    const std::string mesh_path = JoinPath(ctx.stage_dir, "mesh.ply");
    WritePly(mesh_path, mesh, comment);
    report.manifest.outputs["mesh.ply"] = Sha256File(mesh_path);
  }
  if (o.preview) {
    report.manifest.outputs["preview_top.png"] =
        WritePng(JoinPath(ctx.stage_dir, "preview_top.png"),
                 RenderTop(cloud, fused_poses, o.voxel.voxel_size_m, o.preview_max_px, o.preview_top_clip_m));
    report.manifest.outputs["preview_camera.png"] = WritePng(
        JoinPath(ctx.stage_dir, "preview_camera.png"), RenderCamera(cloud, index.intrinsics, fused_poses[0], o.voxel.voxel_size_m));
  }
  report.manifest.timings_s["write"] = SecondsSince(t_write);

  const int64_t peak_rss = PeakRssBytes();
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "session" << YAML::Value << ctx.session->name;
  e << YAML::Key << "poses" << YAML::Value << o.poses;
  e << YAML::Key << "poses_file" << YAML::Value << PoseSourceOf(o.poses).folder + "/" + PoseSourceOf(o.poses).file;
  e << YAML::Key << "first_frame_id" << YAML::Value << first_fused->id;
  e << YAML::Key << "frames_usable" << YAML::Value << usable.size();
  e << YAML::Key << "frames_unusable" << YAML::Value << index.frames.size() - usable.size();
  e << YAML::Key << "frames_without_pose" << YAML::Value << without_pose;
  e << YAML::Key << "frames_failed" << YAML::Value << failed;
  e << YAML::Key << "frames_fused" << YAML::Value << fused;
  e << YAML::Key << "points_integrated" << YAML::Value << integrated_points;
  e << YAML::Key << "voxel_size_m" << YAML::Value << o.voxel.voxel_size_m;
  e << YAML::Key << "voxels" << YAML::Value << voxels.NumVoxels();
  e << YAML::Key << "points" << YAML::Value << cloud.size();
  e << YAML::Key << "mesh" << YAML::Value << o.mesh;
  e << YAML::Key << "tsdf_blocks" << YAML::Value << (tsdf ? tsdf->NumBlocks() : 0);
  e << YAML::Key << "mesh_vertices" << YAML::Value << mesh.vertices.size();
  e << YAML::Key << "triangles" << YAML::Value << mesh.triangles.size();
  e << YAML::Key << "map_memory_bytes" << YAML::Value << map_bytes;
  e << YAML::Key << "tsdf_memory_bytes" << YAML::Value << tsdf_bytes;
  e << YAML::Key << "peak_rss_bytes" << YAML::Value << peak_rss;
  e << YAML::Key << "threads" << YAML::Value << ctx.threads;
  e << YAML::Key << "seconds_per_frame" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "load_thread" << YAML::Value << load_thread_s / n;
  e << YAML::Key << "integrate" << YAML::Value << integrate_s / n;
  e << YAML::Key << "wall" << YAML::Value << fuse_wall_s / n;
  e << YAML::EndMap;
  e << YAML::Key << "frames_per_s" << YAML::Value << n / std::max(fuse_wall_s, 1e-9);
  e << YAML::EndMap;
  const std::string stats = std::string("# fuse_map statistics (counts, bytes, seconds); timings vary run to run\n") +
                            e.c_str() + "\n";
  WriteFileAtomic(JoinPath(ctx.stage_dir, "stats.yaml"), stats);
  report.manifest.outputs["stats.yaml"] = Sha256Hex(stats);

  report.manifest.counts["frames_fused"] = fused;
  report.manifest.counts["frames_without_pose"] = without_pose;
  report.manifest.counts["frames_failed"] = failed;
  report.manifest.counts["voxels"] = static_cast<int64_t>(voxels.NumVoxels());
  report.manifest.counts["points"] = static_cast<int64_t>(cloud.size());
  report.manifest.counts["triangles"] = static_cast<int64_t>(mesh.triangles.size());
  report.manifest.counts["memory_bytes"] = static_cast<int64_t>(map_bytes + tsdf_bytes);
  char buf[256];
  std::snprintf(buf, sizeof(buf), ", %zu points at %.3g m", cloud.size(), o.voxel.voxel_size_m);
  sum << buf;
  if (tsdf) sum << ", " << mesh.triangles.size() << " triangles";
  std::snprintf(buf, sizeof(buf), ", %.1f MB map, %.1f frames/s", (map_bytes + tsdf_bytes) / 1e6,
                n / std::max(fuse_wall_s, 1e-9));
  sum << buf;
  if (failed) sum << "; " << failed << " frames unreadable";
  report.summary = sum.str();
  return report;
}

}  // namespace

VoxelFusionOptions FuseMapOptions::VoxelOptions() const {
  VoxelFusionOptions v = voxel;
  v.depth_filter = depth_filter;
  v.noise = noise;
  return v;
}

TsdfOptions FuseMapOptions::TsdfVolumeOptions() const {
  TsdfOptions t = tsdf;
  t.depth_filter = depth_filter;
  t.noise = noise;
  return t;
}

void FuseMapOptions::Check() const {
  depth_filter.Check("stages.fuse_map.depth_filter.");
  noise.Check("stages.fuse_map.noise.");
  CheckUnder("stages.fuse_map.voxel.", [&] { VoxelOptions().Check(); });
  CheckUnder("stages.fuse_map.tsdf.", [&] { TsdfVolumeOptions().Check(); });
}

FuseMapOptions FuseMapOptionsFromJob(const JobSpec& job) { return StageOptionsFromJob<FuseMapOptions>(job, StageId::kFuseMap); }

const StageDef& FuseMapStage() {
  static const StageDef def = [] {
    StageDef d = MakeStageDef(StageId::kFuseMap, "map/1",
                              "streams posed frames into a voxel map (map.ply) and optionally a TSDF mesh; previews",
                              {}, FuseMapOptionsFromJob);
    d.upstream = Upstream;
    d.cli_aliases = {{"--poses", "stages.fuse_map.poses", "fuse_map trajectory: refined, odometry or reference"}};
    d.plan = Plan;
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
