#include "stages/fuse_map/fuse_map.h"

#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fmt/format.h>
#include <limits>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/core/ordered_prefetch.h"
#include "pipeline/eval/preview.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/ply.h"
#include "pipeline/io/tum_trajectory.h"
#include "stages/extract_frames/laser_frame_files.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kFuseMap;
// The stage whose trajectory stages.fuse_map.poses names, and that file in its folder.
struct PoseSource {
  StageId stage;
  std::string file;
  std::string folder() const { return Identity(stage).folder; }
  std::string name() const { return Identity(stage).name; }
};

PoseSource PoseSourceOf(FusePoses poses) {
  if (poses == FusePoses::kRefined) return {StageId::kRefineBundle, "trajectory.tum"};
  if (poses == FusePoses::kOdometry) return {StageId::kAlignPairs, "trajectory.tum"};
  return {StageId::kExtractFrames, "reference.tum"};
}

std::string Rel(const PoseSource& s, const std::string& name) { return s.folder() + "/" + name; }

// The frames, and the stage whose trajectory stages.fuse_map.poses names (none for the reference).
std::vector<UpstreamInput> Upstream(const JobSpec& job) {
  const FuseMapOptions o = FuseMapOptionsFromJob(job);
  std::vector<UpstreamInput> up = {{StageId::kExtractFrames, "frames"}};
  const PoseSource src = PoseSourceOf(o.poses);
  if (src.stage != StageId::kExtractFrames) {
    std::string hint = " (stages.fuse_map.poses is '" + ToString(o.poses) + "', which reads its " + src.file + ")";
    if (src.stage == StageId::kRefineBundle)
      hint += ", or fuse the odometry: --set stages.fuse_map.poses=odometry (or --poses odometry)";
    up.emplace_back(src.stage, "poses", hint);
  }
  return up;
}

// The chosen trajectory, only as listed (with its SHA-256) in its stage's manifest.
std::vector<StampedPose> ReadPoses(const StageContext& ctx, const FuseMapOptions& o, std::string* path_out) {
  const PoseSource src = PoseSourceOf(o.poses);
  const std::string dir = ctx.DirOf(src.stage);
  const std::string path = JoinPath(dir, src.file);
  *path_out = path;
  const Manifest m = ReadManifest(dir);
  const auto it = m.outputs.find(src.file);
  if (it == m.outputs.end())
    throw InputError(path, std::string("not listed in ") + Rel(src, kManifestName) + " outputs" +
                               (o.poses == FusePoses::kReference
                                    ? " (the source has no ground-truth poses; use poses: odometry)"
                                    : " (a file left by an older run is not used; rerun " + src.name() + ")"));
  if (!FileExists(path))
    throw InputError(path, "missing (listed in " + Rel(src, kManifestName) + "; rerun " + src.name() + ")");
  if (Sha256File(path) != it->second)
    throw InputError(path, "content differs from the SHA-256 in " + Rel(src, kManifestName) +
                               " (changed after the stage ran; rerun " + src.name() + ")");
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
    if (it != poses.begin() && (!best || t - std::prev(it)->timestamp_s <= best->timestamp_s - t))
      best = &*std::prev(it);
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

struct LoadedFrame {
  Frame frame;
  ItemFailure failure;  // reason empty when loaded
  double seconds = 0;
};

constexpr const char* kOutputs[] = {"map.ply",    "map.pcd",         "mesh.ply",
                                    "stats.yaml", "preview_top.png", "preview_camera.png"};

// What the fusion loop did.
struct FuseResult {
  std::vector<Rigid3d> fused_poses;  // world_from_cam of the fused frames, in order
  const FrameEntry* first_fused = nullptr;
  int64_t failed = 0, integrated_points = 0;
  double load_thread_s = 0, integrate_s = 0, wall_s = 0;
};

// Integrates the posed frames into voxels (and tsdf when not null), in frame order. Frames are
// decoded ahead on threads - 1 background threads (OrderedPrefetch, a few frames ahead) while the
// current one is integrated (the fusion library parallelises inside a frame, on all threads);
// each frame is dropped once integrated. With one thread, load and integrate alternate on it.
// (threads - 1 loaders: the decoders get the cycles the integration leaves.) Unreadable and
// rejected frames go to report->failures.
FuseResult FuseFrames(const StageContext& ctx, const FrameIndex& index, const std::string& frames_dir,
                      const std::vector<PosedFrame>& posed, VoxelMap* voxels, TsdfVolume* tsdf, StageReport* report) {
  FuseResult r;
  const int n = static_cast<int>(posed.size());
  Progress progress(Identity(kStage).name + " " + ctx.session->name, n, "frames", ctx.quiet);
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
  uint64_t held = 0, max_growth = 0;  // bytes of the map(s) now, and the most one frame added
  for (int i = 0; i < n; ++i) {
    LoadedFrame s = prefetch ? prefetch->Take(i) : load(i);
    const PosedFrame& pf = posed[i];
    r.load_thread_s += s.seconds;
    if (s.failure.reason.empty()) {
      const auto t0 = std::chrono::steady_clock::now();
      RequireMemory(held + max_growth, std::string(tsdf ? "the voxel map and TSDF" : "the voxel map") + " with frame " +
                                           std::to_string(pf.entry->id) +
                                           " (held now + the largest growth of one frame so far)");
      try {
        const VoxelIntegrateStats st =
            voxels->Integrate(s.frame.color, s.frame.depth_m, s.frame.intrinsics, pf.world_from_cam);
        if (tsdf) tsdf->Integrate(s.frame.color, s.frame.depth_m, s.frame.intrinsics, pf.world_from_cam);
        const uint64_t now = voxels->MemoryBytes() + (tsdf ? tsdf->MemoryBytes() : 0);
        max_growth = std::max(max_growth, now > held ? now - held : 0);
        held = now;
        RequireMemory(held, std::string(tsdf ? "the voxel map and TSDF" : "the voxel map") + " after frame " +
                                std::to_string(pf.entry->id));  // the first frame has no growth to go by
        r.integrated_points += static_cast<int64_t>(st.points_integrated);
        r.fused_poses.push_back(pf.world_from_cam);
        if (!r.first_fused) r.first_fused = pf.entry;
      } catch (const InputError& e) {
        s.failure = {static_cast<int64_t>(pf.entry->id), "bad_frame", e.what()};
      }
      r.integrate_s += SecondsSince(t0);
    }
    if (!s.failure.reason.empty()) {
      ++r.failed;
      report->failures.push_back(s.failure);
    }
    progress.Tick();
  }
  prefetch.reset();
  progress.Done();
  r.wall_s = SecondsSince(t_fuse);
  return r;
}

// map.ply, mesh.ply (with a TSDF) and the previews into the stage folder and the manifest.
void WriteMapFiles(const StageContext& ctx, const FuseMapOptions& o, const Intrinsics& K, const PointCloud& cloud,
                   const TriangleMesh* mesh, const std::vector<Rigid3d>& fused_poses, StageReport* report) {
  const std::string comment = "rgbd-recon fuse_map, session " + ctx.session->name + ", poses " + ToString(o.poses) +
                              ", world frame of " + Rel(PoseSourceOf(o.poses), PoseSourceOf(o.poses).file);
  const std::string map_path = JoinPath(ctx.stage_dir, "map.ply");
  WritePly(map_path, cloud, comment);
  report->manifest.outputs["map.ply"] = Sha256File(map_path);
  const std::string pcd_path = JoinPath(ctx.stage_dir, "map.pcd");
  WritePcd(pcd_path, cloud, comment);
  report->manifest.outputs["map.pcd"] = Sha256File(pcd_path);
  if (mesh) {
    const std::string mesh_path = JoinPath(ctx.stage_dir, "mesh.ply");
    WritePly(mesh_path, *mesh, comment);
    report->manifest.outputs["mesh.ply"] = Sha256File(mesh_path);
  }
  if (o.preview) {
    double metres_per_px = 0;
    cv::Mat top =
        RenderTop(cloud, fused_poses, o.voxel.voxel_size_m, o.preview_max_px, o.preview_top_clip_m, &metres_per_px);
    DrawScaleBar(top, metres_per_px);
    report->manifest.outputs["preview_top.png"] = WritePng(JoinPath(ctx.stage_dir, "preview_top.png"), top);
    report->manifest.outputs["preview_camera.png"] = WritePng(
        JoinPath(ctx.stage_dir, "preview_camera.png"), RenderCamera(cloud, K, fused_poses[0], o.voxel.voxel_size_m));
  }
}

// Sizes of what was fused and extracted (stats.yaml, the manifest counts and the summary).
struct MapSizes {
  size_t frames_usable = 0, frames_unusable = 0, voxels = 0, points = 0, tsdf_blocks = 0, mesh_vertices = 0,
         triangles = 0, map_bytes = 0, tsdf_bytes = 0, points_without_normal = 0;
};

// stats.yaml text: counts, bytes and seconds (timings vary run to run).
std::string FuseStatsYaml(const StageContext& ctx, const FuseMapOptions& o, const FuseResult& f, int64_t without_pose,
                          int n, const MapSizes& m) {
  const int64_t fused = static_cast<int64_t>(f.fused_poses.size());
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "session" << YAML::Value << ctx.session->name;
  e << YAML::Key << "poses" << YAML::Value << ToString(o.poses);
  e << YAML::Key << "poses_file" << YAML::Value << Rel(PoseSourceOf(o.poses), PoseSourceOf(o.poses).file);
  e << YAML::Key << "first_frame_id" << YAML::Value << f.first_fused->id;
  e << YAML::Key << "frames_usable" << YAML::Value << m.frames_usable;
  e << YAML::Key << "frames_unusable" << YAML::Value << m.frames_unusable;
  e << YAML::Key << "frames_without_pose" << YAML::Value << without_pose;
  e << YAML::Key << "frames_failed" << YAML::Value << f.failed;
  e << YAML::Key << "frames_fused" << YAML::Value << fused;
  e << YAML::Key << "points_integrated" << YAML::Value << f.integrated_points;
  e << YAML::Key << "voxel_size_m" << YAML::Value << o.voxel.voxel_size_m;
  e << YAML::Key << "voxels" << YAML::Value << m.voxels;
  e << YAML::Key << "points" << YAML::Value << m.points;
  e << YAML::Key << "points_without_normal_dropped" << YAML::Value << m.points_without_normal;
  e << YAML::Key << "mesh" << YAML::Value << o.mesh;
  e << YAML::Key << "tsdf_blocks" << YAML::Value << m.tsdf_blocks;
  e << YAML::Key << "mesh_vertices" << YAML::Value << m.mesh_vertices;
  e << YAML::Key << "triangles" << YAML::Value << m.triangles;
  e << YAML::Key << "map_memory_bytes" << YAML::Value << m.map_bytes;
  e << YAML::Key << "tsdf_memory_bytes" << YAML::Value << m.tsdf_bytes;
  e << YAML::Key << "peak_rss_bytes" << YAML::Value << PeakRssBytes();
  e << YAML::Key << "threads" << YAML::Value << ctx.threads;
  e << YAML::Key << "seconds_per_frame" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "load_thread" << YAML::Value << f.load_thread_s / n;
  e << YAML::Key << "integrate" << YAML::Value << f.integrate_s / n;
  e << YAML::Key << "wall" << YAML::Value << f.wall_s / n;
  e << YAML::EndMap;
  e << YAML::Key << "frames_per_s" << YAML::Value << n / std::max(f.wall_s, 1e-9);
  e << YAML::EndMap;
  return std::string("# fuse_map statistics (counts, bytes, seconds); timings vary run to run\n") + e.c_str() + "\n";
}

// fuse_map for a laser session: every posed scan's returns (laser/NNNNNN.points.f32) in world
// coordinates, averaged per voxel (fusion VoxelMeanPoints at voxel.voxel_size_m, voxel.min_observations).
// The depth filter, surface projection, TSDF mesh and previews are for pinhole depth images: not run.
// Per laser return: its world point (12 bytes) and at most one voxel of VoxelMeanPoints' std::map
// (24-byte key + 32-byte sum + 32 bytes of tree node), checked before each scan joins.
constexpr uint64_t kLaserFuseBytesPerPoint = 12 + 24 + 32 + 32;
constexpr const char* kLaserFuseWhat = "the laser returns with the next scan and their voxels (100 bytes each)";

StageReport ExecuteLaser(const StageContext& ctx, const FuseMapOptions& o, const FrameIndex& index,
                         const std::vector<PosedFrame>& posed, int64_t without_pose) {
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const auto t0 = std::chrono::steady_clock::now();
  StageReport report;
  std::vector<Eigen::Vector3f> world;
  int64_t fused = 0;
  for (const PosedFrame& pf : posed) {
    try {
      const std::vector<Eigen::Vector3f> scan = ValidLaserPoints(ReadLaserPoints(frames_dir, index, *pf.entry));
      RequireMemory((world.size() + scan.size()) * kLaserFuseBytesPerPoint, kLaserFuseWhat);
      for (const Eigen::Vector3f& p : scan) world.push_back((pf.world_from_cam * p.cast<double>()).cast<float>());
      ++fused;
    } catch (const InputError& e) {
      report.failures.push_back({static_cast<int64_t>(pf.entry->id), "unreadable_frame", e.what()});
    }
  }
  const PointCloud cloud =
      VoxelMeanPoints(world, o.voxel.voxel_size_m, static_cast<int>(std::max<uint32_t>(1, o.voxel.min_observations)));
  report.manifest.timings_s["fuse"] = SecondsSince(t0);
  FailAboveFraction(static_cast<int64_t>(report.failures.size()), static_cast<int64_t>(posed.size()),
                    o.max_failed_fraction, "frames", &report);
  if (report.status == StageStatus::kFailed || cloud.size() == 0) {
    report.status = StageStatus::kFailed;
    report.summary = fmt::format("{} scans fused, {} points; no map written", fused, cloud.size());
    return report;
  }
  const std::string map_path = JoinPath(ctx.stage_dir, "map.ply");
  WritePly(map_path, cloud,
           "rgbd-recon fuse_map, session " + ctx.session->name + ", laser scans, poses " + ToString(o.poses) +
               ", world frame of " + Rel(PoseSourceOf(o.poses), PoseSourceOf(o.poses).file));
  report.manifest.outputs["map.ply"] = Sha256File(map_path);
  const std::string stats = fmt::format(
      "# fuse_map statistics, laser session (voxel means of the scans' returns; no mesh, no previews)\n"
      "session: {}\nposes: {}\nframes_fused: {}\nframes_without_pose: {}\npoints_integrated: {}\n"
      "voxel_size_m: {}\npoints: {}\n",
      ctx.session->name, ToString(o.poses), fused, without_pose, world.size(), o.voxel.voxel_size_m, cloud.size());
  WriteFileAtomic(JoinPath(ctx.stage_dir, "stats.yaml"), stats);
  report.manifest.outputs["stats.yaml"] = Sha256Hex(stats);
  report.manifest.counts["frames_fused"] = fused;
  report.manifest.counts["frames_without_pose"] = without_pose;
  report.manifest.counts["points"] = static_cast<int64_t>(cloud.size());
  report.summary = fmt::format("{} laser scans fused, {} points at {:.3g} m (voxel means; no mesh, no previews)", fused,
                               cloud.size(), o.voxel.voxel_size_m);
  return report;
}

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  const FuseMapOptions o = FuseMapOptionsFromJob(*ctx.job);
  // This stage's own files from an earlier run go first: a run that fails leaves no map behind
  // that could pass for current (nothing else in the folder is touched).
  for (const char* f : kOutputs) std::remove(JoinPath(ctx.stage_dir, f).c_str());
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  std::string poses_path;
  const std::vector<StampedPose> poses = ReadPoses(ctx, o, &poses_path);
  const std::vector<const FrameEntry*> usable = index.OkFrames();
  int64_t without_pose = 0;
  const std::vector<PosedFrame> posed = MatchPoses(usable, poses, o.pose_max_dt_s, &without_pose);
  if (posed.empty())
    throw InputError(poses_path, "no frame of " + Identity(StageId::kExtractFrames).folder + "/" + kFrameIndexName +
                                     " (" + std::to_string(usable.size()) +
                                     " usable) has a pose within pose_max_dt_s = " + std::to_string(o.pose_max_dt_s) +
                                     " s among its " + std::to_string(poses.size()) + " poses");
  if (IsLaserSource(ctx.session->source)) return ExecuteLaser(ctx, o, index, posed, without_pose);

  VoxelMap voxels(o.VoxelOptions());
  std::unique_ptr<TsdfVolume> tsdf;
  if (o.mesh) tsdf = std::make_unique<TsdfVolume>(o.TsdfVolumeOptions());
  StageReport report;
  const int n = static_cast<int>(posed.size());
  const FuseResult f = FuseFrames(ctx, index, frames_dir, posed, &voxels, tsdf.get(), &report);
  report.manifest.timings_s["fuse"] = f.wall_s;
  const int64_t fused = static_cast<int64_t>(f.fused_poses.size());
  std::ostringstream sum;
  sum << fused << " frames fused";
  if (without_pose) sum << " (" << without_pose << " without pose)";
  FailAboveFraction(f.failed, n, o.max_failed_fraction, "frames", &report);
  if (report.status == StageStatus::kFailed || fused == 0) {
    report.status = StageStatus::kFailed;
    report.summary = sum.str() + report.summary + (fused == 0 ? "; nothing fused, no map written" : "; no map written");
    return report;
  }

  const auto t_extract = std::chrono::steady_clock::now();
  PointCloud cloud = voxels.ExtractPoints();
  const size_t points_without_normal = DropPointsWithoutNormal(&cloud);  // zero normals: no tool wants them
  TriangleMesh mesh;
  if (tsdf) mesh = tsdf->ExtractMesh();
  report.manifest.timings_s["extract"] = SecondsSince(t_extract);
  MapSizes m;
  m.frames_usable = usable.size();
  m.frames_unusable = index.frames.size() - usable.size();
  m.voxels = voxels.NumVoxels();
  m.points = cloud.size();
  m.points_without_normal = points_without_normal;
  m.tsdf_blocks = tsdf ? tsdf->NumBlocks() : 0;
  m.mesh_vertices = mesh.vertices.size();
  m.triangles = mesh.triangles.size();
  m.map_bytes = voxels.MemoryBytes();
  m.tsdf_bytes = tsdf ? tsdf->MemoryBytes() : 0;

  const auto t_write = std::chrono::steady_clock::now();
  WriteMapFiles(ctx, o, index.intrinsics, cloud, tsdf ? &mesh : nullptr, f.fused_poses, &report);
  report.manifest.timings_s["write"] = SecondsSince(t_write);
  const std::string stats = FuseStatsYaml(ctx, o, f, without_pose, n, m);
  WriteFileAtomic(JoinPath(ctx.stage_dir, "stats.yaml"), stats);
  report.manifest.outputs["stats.yaml"] = Sha256Hex(stats);

  report.manifest.counts["frames_fused"] = fused;
  report.manifest.counts["frames_without_pose"] = without_pose;
  report.manifest.counts["frames_failed"] = f.failed;
  report.manifest.counts["voxels"] = static_cast<int64_t>(m.voxels);
  report.manifest.counts["points"] = static_cast<int64_t>(m.points);
  report.manifest.counts["points_without_normal_dropped"] = static_cast<int64_t>(m.points_without_normal);
  report.manifest.counts["triangles"] = static_cast<int64_t>(m.triangles);
  report.manifest.counts["memory_bytes"] = static_cast<int64_t>(m.map_bytes + m.tsdf_bytes);
  sum << fmt::format(", {} points at {:.3g} m", m.points, o.voxel.voxel_size_m);
  if (tsdf) sum << ", " << m.triangles << " triangles";
  sum << fmt::format(", {:.1f} MB map, {:.1f} frames/s", (m.map_bytes + m.tsdf_bytes) / 1e6,
                     n / std::max(f.wall_s, 1e-9));
  if (f.failed) sum << "; " << f.failed << " frames unreadable";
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

FuseMapOptions FuseMapOptionsFromJob(const JobSpec& job) {
  return StageOptionsFromJob<FuseMapOptions>(job, StageId::kFuseMap);
}

const StageDef& FuseMapStage() {
  static const StageDef def = [] {
    // map/2: points without a normal dropped, map.pcd, a scale bar on preview_top.png.
    StageDef d = MakeStageDef(StageId::kFuseMap, "map/2",
                              "streams posed frames into a voxel map (map.ply) and optionally a TSDF mesh; previews",
                              {}, FuseMapOptionsFromJob);
    d.upstream = Upstream;
    d.cli_aliases = {{"--poses", "stages.fuse_map.poses", "fuse_map trajectory: refined, odometry or reference"}};
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
