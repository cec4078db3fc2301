#include "stages/extract_frames/extract_frames.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "pipeline/calib/depth_registration.h"
#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/png_fast_write.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/sources/frame_source.h"
#include "pipeline/sources/laser_scan.h"
#include "pipeline/sources/range_image.h"
#include "pipeline/sources/synthetic.h"
#include "pipeline/sources/synthetic_laser.h"
#include "pipeline/sources/synthetic_session.h"
#include "stages/extract_frames/laser_frame_files.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kExtractFrames;
// Bumped when the laser frame files change for the same inputs.
constexpr int kLaserFramesRevision = 1;

// The frames a session contributes, after range/stride/max_frames, with the camera resolved.
struct Selection {
  SessionSource source;
  Intrinsics intrinsics;
  double depth_scale = 5000;
  std::optional<DepthRegistration> registration;  // camera.depth_registration: estimated (then intrinsics = colour's)
};

// camera.depth_registration: estimated: the calibrate_extrinsics stage's colour_from_depth (its file's path).
std::string DepthRegistrationFile(const StageContext& ctx) {
  if (ctx.session->camera.depth_registration != "estimated") return "";
  return JoinPath(ctx.DirOf(StageId::kCalibrateExtrinsics), "extrinsics.yaml");
}

Intrinsics ResolveIntrinsics(const SessionSpec& s, const SessionSource& src, const std::string& job_file) {
  if (!s.camera.from_source) return s.camera.intrinsics;
  if (src.intrinsics) return *src.intrinsics;
  if (auto k = TumIntrinsicsFromFolderName(src.root)) return *k;
  throw ConfigError(
      "the source gives no intrinsics and the folder name names no known TUM camera "
      "(freiburg1/2/3): set camera {fx, fy, cx, cy, width, height, distortion}",
      "sessions." + s.name + ".camera", job_file, s.line);
}

Selection Select(const JobSpec& job, const SessionSpec& s, const ExtractFramesOptions& o) {
  Selection sel;
  SourceOptions so;
  so.association_max_dt_s = o.association_max_dt_s;
  const bool rendered_laser = s.source == SourceType::kSyntheticLaser;
  const std::string type = s.source == SourceType::kSynthetic ? "tum" : rendered_laser ? "uos" : SourceName(s.source);
  sel.source = OpenSession(type, s.path, so);
  std::vector<FrameRecord> kept;
  const int n = static_cast<int>(sel.source.frames.size());
  const int last = s.frames.last < 0 ? n - 1 : std::min(s.frames.last, n - 1);
  for (int i = s.frames.first; i <= last; i += s.frames.stride) {
    if (o.max_frames > 0 && static_cast<int>(kept.size()) >= o.max_frames) break;
    kept.push_back(sel.source.frames[i]);
    kept.back().id = static_cast<frame_id_t>(kept.size() - 1);
  }
  if (kept.empty())
    throw InputError(s.path, "no frames selected (source lists " + std::to_string(n) +
                                 ", frames.first = " + std::to_string(s.frames.first) + ")");
  sel.source.frames = std::move(kept);
  sel.source.has_ground_truth = std::any_of(sel.source.frames.begin(), sel.source.frames.end(),
                                            [](const FrameRecord& f) { return f.world_from_cam.has_value(); });
  if (sel.source.laser) return sel;  // laser frames: the image geometry comes from the scans (laser.yaml)
  sel.intrinsics = ResolveIntrinsics(s, sel.source, job.file);
  sel.depth_scale = s.depth_scale > 0 ? s.depth_scale : sel.source.depth_scale;
  return sel;
}

std::string OptionsYaml(const JobSpec& job, const SessionSpec& s) {
  ExtractFramesOptions o = ExtractFramesOptionsFromJob(job);
  std::string y = OptionsToYaml(o);
  if (s.source == SourceType::kSynthetic) y += "\nsynthetic:\n" + ResolvedSyntheticYaml(job, s);
  if (IsLaserSource(s.source)) {
    LaserImageOptions lo = s.laser;
    y += "\nlaser:\n" + OptionsToYaml(lo) + "\nlaser_frames_revision: " + std::to_string(kLaserFramesRevision);
  }
  if (s.source == SourceType::kSyntheticLaser) y += "\n" + ResolvedSyntheticLaserYaml(job, s);
  return y;
}

StagePlan Plan(const StageContext& ctx) {
  const JobSpec& job = *ctx.job;
  const SessionSpec& s = *ctx.session;
  StagePlan p;
  p.config_hash = ConfigHash(Identity(kStage).name, OptionsYaml(job, s), s);
  if (const std::string f = DepthRegistrationFile(ctx); !f.empty())
    p.inputs["depth_registration"] = FileExists(f) ? Sha256File(f) : "missing";
  if (s.source == SourceType::kSyntheticLaser) {  // as synthetic: the options and the revision
    p.inputs["source"] = "synthetic laser revision " + std::to_string(kSyntheticLaserRevision);
    return p;
  }
  if (s.source == SourceType::kSynthetic) {
    // Rendered from the options alone: the config hash covers them; the renderer revision
    // (synthetic.h) reruns the stage when the renderer's output changes.
    p.inputs["source"] = "synthetic renderer revision " + std::to_string(kSyntheticRendererRevision);
    return p;
  }
  const Selection sel = Select(job, s, ExtractFramesOptionsFromJob(job));
  // Fingerprint of the selected source files (name, size, mtime), as make would: cheap, and any
  // replaced file reruns the stage.
  Sha256 h;
  for (const auto& f : sel.source.frames) {
    if (sel.source.laser) {  // the scan and the pose files next to it
      const std::string stem = f.scan_path.substr(0, f.scan_path.rfind('.'));
      std::ostringstream ss;
      ss << f.id << ' ' << f.timestamp_ns << ' ' << f.scan_path;
      for (const std::string& path : {f.scan_path, stem + ".frames", stem + ".pose"})
        ss << ' ' << FileSizeBytes(path) << ' ' << FileMtimeNs(path);
      h.Update(ss.str() + '\n');
      continue;
    }
    std::ostringstream ss;
    ss << f.id << ' ' << f.timestamp_ns << ' ' << f.depth_timestamp_ns << ' ' << f.color_path << ' '
       << FileSizeBytes(f.color_path) << ' ' << FileMtimeNs(f.color_path) << ' ' << f.depth_path << ' '
       << FileSizeBytes(f.depth_path) << ' ' << FileMtimeNs(f.depth_path) << ' ' << (f.world_from_cam ? 1 : 0) << '\n';
    h.Update(ss.str());
  }
  for (const char* aux : {"groundtruth.txt", "intrinsics.txt", "camera-intrinsics.txt", "trajectory.log"}) {
    const std::string path = JoinPath(s.path, aux);
    h.Update(std::string(aux) + ' ' + std::to_string(FileSizeBytes(path)) + ' ' + std::to_string(FileMtimeNs(path)) +
             '\n');
  }
  p.inputs["source"] = h.HexDigest();
  return p;
}

struct FrameResult {
  FrameEntry entry;
  std::string color_sha, depth_sha;
  std::string detail;
  std::vector<std::pair<std::string, std::string>> laser_files;  // laser frames: (relative path, SHA-256)
};

FrameResult ExtractOne(const FrameRecord& rec, const Selection& sel, const ExtractFramesOptions& o, bool undistort,
                       const cv::Mat& map1, const cv::Mat& map2, const std::string& dir) {
  FrameResult r;
  FrameEntry& e = r.entry;
  e.id = rec.id;
  e.timestamp_ns = rec.timestamp_ns;
  e.depth_timestamp_ns = rec.depth_timestamp_ns != 0 ? rec.depth_timestamp_ns : rec.timestamp_ns;
  e.has_pose = rec.world_from_cam.has_value();
  if (e.has_pose) e.world_from_cam = *rec.world_from_cam;
  const std::string name = fmt::format("{:06}", rec.id);
  e.color_file = "color/" + name + ".png";
  e.depth_file = "depth/" + name + ".exr";
  cv::Mat color, depth;
  try {
    color = LoadColor(rec.color_path);
  } catch (const InputError& err) {
    e.status = FileExists(rec.color_path) ? FrameStatus::kCorruptColor : FrameStatus::kMissingColor;
    r.detail = err.what();
    return r;
  }
  try {
    depth = LoadDepthMetres(rec.depth_path, sel.depth_scale);
    if (sel.registration) RegisterDepthFrame(*sel.registration, &depth, e.has_pose ? &e.world_from_cam : nullptr);
  } catch (const InputError& err) {
    e.status = FileExists(rec.depth_path) ? FrameStatus::kCorruptDepth : FrameStatus::kMissingDepth;
    r.detail = err.what();
    return r;
  }
  if (color.size() != depth.size() || color.cols != sel.intrinsics.width || color.rows != sel.intrinsics.height) {
    e.status = FrameStatus::kSizeMismatch;
    r.detail = rec.color_path + ": colour " + std::to_string(color.cols) + "x" + std::to_string(color.rows) +
               ", depth " + std::to_string(depth.cols) + "x" + std::to_string(depth.rows) + ", camera " +
               std::to_string(sel.intrinsics.width) + "x" + std::to_string(sel.intrinsics.height);
    return r;
  }
  if (undistort) {
    // Per-thread outputs, reused frame after frame: fresh image buffers are fresh pages, each
    // faulted in on first write. Nothing of this frame's images outlives the call.
    thread_local cv::Mat c2, d2;
    cv::remap(color, c2, map1, map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    // Nearest neighbour: interpolating across a depth edge would invent surfaces.
    cv::remap(depth, d2, map1, map2, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
    color = c2;
    depth = d2;
  }
  thread_local std::vector<float> valid;
  valid.clear();
  valid.reserve(depth.total());
  for (int v = 0; v < depth.rows; ++v) {
    float* row = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u) {
      float& z = row[u];
      if (!std::isfinite(z) || z < o.min_depth_m || z > o.max_depth_m) z = 0.0f;
      if (z > 0) valid.push_back(z);
    }
  }
  e.valid_depth_pixels = static_cast<uint32_t>(valid.size());
  if (valid.empty()) {
    e.status = FrameStatus::kNoValidDepth;
    r.detail = rec.depth_path + ": no valid depth in [" + std::to_string(o.min_depth_m) + ", " +
               std::to_string(o.max_depth_m) + "] m";
    return r;
  }
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  e.median_depth_m = valid[valid.size() / 2];
  // libdeflate: about 2.5x faster than cv::imencode; level 0 stores (every later read a copy).
  const std::vector<uchar> png = EncodePngFast(color, o.png_compression);
  const std::string cpath = JoinPath(dir, e.color_file), dpath = JoinPath(dir, e.depth_file);
  WriteFileAtomic(cpath, png.data(), png.size());
  r.color_sha = Sha256Hex(png.data(), png.size());
  r.depth_sha = WriteDepthExr(dpath, depth, o.exr_compression);
  e.content_digest = Sha256Hex(r.color_sha + r.depth_sha);
  return r;
}

// A laser frame (sources/range_image.h): the 8-bit diagonal bearing-angle image where the colour
// image of an RGB-D frame goes (so cache_features detects on it unchanged), the range image
// (metres, 0 = invalid) where the depth goes, and under laser/ the float bearing angle (EXR,
// radians), the validity mask (PNG, 255 = valid) and the per-pixel sensor-frame points and unit
// beams (raw float32 little-endian, rows x cols x 3). The layout and the file formats: laser.yaml.
FrameResult ExtractLaserOne(const FrameRecord& rec, const Selection& sel, const LaserImageOptions& lo,
                            const std::string& dir, cv::Size* size) {
  FrameResult r;
  FrameEntry& e = r.entry;
  e.id = rec.id;
  e.timestamp_ns = rec.timestamp_ns;
  e.depth_timestamp_ns = rec.timestamp_ns;
  e.has_pose = rec.world_from_cam.has_value();
  if (e.has_pose) e.world_from_cam = *rec.world_from_cam;
  const std::string name = fmt::format("{:06}", rec.id);
  e.color_file = "color/" + name + ".png";
  e.depth_file = "depth/" + name + ".exr";
  RangeImage im;
  try {
    im = BuildRangeImage(LoadScan(sel.source, rec), lo, rec.scan_path);
  } catch (const InputError& err) {
    e.status = FileExists(rec.scan_path) ? FrameStatus::kCorruptDepth : FrameStatus::kMissingDepth;
    r.detail = err.what();
    return r;
  }
  *size = im.range_m.size();
  std::vector<float> valid;
  for (int v = 0; v < im.rows(); ++v)
    for (int u = 0; u < im.cols(); ++u)
      if (im.valid.at<uint8_t>(v, u)) valid.push_back(im.range_m.at<float>(v, u));
  e.valid_depth_pixels = static_cast<uint32_t>(valid.size());
  if (valid.empty()) {
    e.status = FrameStatus::kNoValidDepth;
    r.detail = rec.scan_path + ": no valid return in the range image";
    return r;
  }
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  e.median_depth_m = valid[valid.size() / 2];
  const cv::Mat ba = BearingAngleImage(im.points, im.valid, BearingNeighbour::kDiagonal);
  cv::Mat ba_bgr;
  cv::cvtColor(BearingAngleToU8(ba), ba_bgr, cv::COLOR_GRAY2BGR);
  const auto write_png = [&](const std::string& rel, const cv::Mat& img) {
    std::vector<uchar> png;
    cv::imencode(".png", img, png, {cv::IMWRITE_PNG_COMPRESSION, 3});
    WriteFileAtomic(JoinPath(dir, rel), png.data(), png.size());
    return Sha256Hex(png.data(), png.size());
  };
  const auto write_f32 = [&](const std::string& rel, const cv::Mat& m) {
    CV_Assert(m.isContinuous());
    WriteFileAtomic(JoinPath(dir, rel), m.data, m.total() * m.elemSize());
    return Sha256Hex(m.data, m.total() * m.elemSize());
  };
  r.color_sha = write_png(e.color_file, ba_bgr);
  r.depth_sha = WriteDepthExr(JoinPath(dir, e.depth_file), im.range_m);
  const std::string ba_file = "laser/" + name + ".ba.exr";
  r.laser_files.push_back({ba_file, WriteDepthExr(JoinPath(dir, ba_file), ba)});
  r.laser_files.push_back({"laser/" + name + ".mask.png", write_png("laser/" + name + ".mask.png", im.valid)});
  r.laser_files.push_back({"laser/" + name + ".points.f32", write_f32("laser/" + name + ".points.f32", im.points)});
  r.laser_files.push_back({"laser/" + name + ".beams.f32", write_f32("laser/" + name + ".beams.f32", im.directions)});
  std::string all = r.color_sha + r.depth_sha;
  for (const auto& [f, sha] : r.laser_files) all += sha;
  e.content_digest = Sha256Hex(all);
  return r;
}

std::string LaserYaml(const SessionSpec& s, const cv::Size& size) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Comment("laser frames (sources/range_image.h): images are rows x cols, row-major");
  e << YAML::Key << "sensor" << YAML::Value << "laser";
  e << YAML::Key << "source" << YAML::Value << SourceName(s.source);
  e << YAML::Key << "layout" << YAML::Value << s.laser.layout;
  e << YAML::Key << "rows" << YAML::Value << size.height << YAML::Key << "cols" << YAML::Value << size.width;
  e << YAML::Key << "bearing_neighbour" << YAML::Value << "diagonal";
  e << YAML::Key << "files" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "color/NNNNNN.png" << YAML::Value << "bearing angle, 8-bit grey as BGR, round(BA * 255 / pi)";
  e << YAML::Key << "depth/NNNNNN.exr" << YAML::Value << "range from the sensor origin, m, 0 = invalid";
  e << YAML::Key << "laser/NNNNNN.ba.exr" << YAML::Value << "bearing angle, float, rad, 0 = undefined";
  e << YAML::Key << "laser/NNNNNN.mask.png" << YAML::Value << "validity, 8-bit, 255 = a return";
  e << YAML::Key << "laser/NNNNNN.points.f32" << YAML::Value
    << "sensor-frame point per pixel, float32 little-endian x y z, m, 0 where invalid";
  e << YAML::Key << "laser/NNNNNN.beams.f32" << YAML::Value
    << "unit beam direction per pixel, float32 little-endian x y z (0 where unknown)";
  e << YAML::EndMap;
  e << YAML::Key << "intrinsics" << YAML::Value
    << "nominal (fx = fy = 1, centre): laser frames are not pinhole images; use the points and beams";
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

std::string IntrinsicsYaml(const Intrinsics& k) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Comment("intrinsics of the extracted (undistorted) images; pixels, u right, v down");
  e << YAML::Key << "width" << YAML::Value << k.width << YAML::Key << "height" << YAML::Value << k.height;
  e << YAML::Key << "fx" << YAML::Value << k.fx << YAML::Key << "fy" << YAML::Value << k.fy;
  e << YAML::Key << "cx" << YAML::Value << k.cx << YAML::Key << "cy" << YAML::Value << k.cy;
  e << YAML::Key << "distortion" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (double d : k.distortion) e << d;
  e << YAML::EndSeq << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

// Undistortion maps of k onto itself (same K: pixel scale unchanged, border pixels without a
// source go to 0).
void UndistortMaps(const Intrinsics& k, cv::Mat* map1, cv::Mat* map2) {
  const cv::Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const cv::Mat D =
      (cv::Mat_<double>(1, 5) << k.distortion[0], k.distortion[1], k.distortion[2], k.distortion[3], k.distortion[4]);
  cv::initUndistortRectifyMap(K, D, cv::noArray(), K, cv::Size(k.width, k.height), CV_32FC1, *map1, *map2);
}

// frames.tsv row of e (times in s, depth in m, depth delay in ms).
std::string FramesTsvRow(const FrameEntry& e) {
  return fmt::format("{}\t{:.6f}\t{}\t{}\t{}\t{:.4f}\t{}\t{:.3f}\n", e.id, e.timestamp_ns * 1e-9, ToString(e.status),
                     e.ok() ? e.color_file : "-", e.ok() ? e.depth_file : "-", e.median_depth_m, e.valid_depth_pixels,
                     (e.depth_timestamp_ns - e.timestamp_ns) * 1e-6);
}

// frames.yaml (the index), frames.tsv, intrinsics.yaml and reference.tum (when any frame has a
// reference pose) from the extracted frames; failed frames into report->failures. Returns the
// number of usable frames.
int64_t WriteFrameTables(const StageContext& ctx, const Intrinsics& out_k, const std::vector<FrameResult>& results,
                         StageReport* report, size_t* with_reference) {
  const SessionSpec& s = *ctx.session;
  FrameIndex index;
  index.session = s.name;
  index.intrinsics = out_k;
  index.timing = s.sensor_timing;
  index.noise = s.sensor_noise;
  std::string tsv = "# id\ttimestamp_s\tstatus\tcolor\tdepth\tmedian_depth_m\tvalid_depth_pixels\tdepth_delay_ms\n";
  std::vector<StampedPose> reference;
  int64_t ok = 0;
  for (const FrameResult& r : results) {
    index.frames.push_back(r.entry);
    const FrameEntry& e = r.entry;
    tsv += FramesTsvRow(e);
    if (!e.ok()) {
      report->failures.push_back({static_cast<int64_t>(e.id), ToString(e.status), r.detail});
      continue;
    }
    ++ok;
    report->manifest.outputs[e.color_file] = r.color_sha;
    report->manifest.outputs[e.depth_file] = r.depth_sha;
    for (const auto& [f, sha] : r.laser_files) report->manifest.outputs[f] = sha;
    if (e.has_pose) reference.push_back({e.timestamp_ns * 1e-9, e.world_from_cam});
  }
  report->manifest.outputs[kFrameIndexName] = WriteFrameIndex(JoinPath(ctx.stage_dir, kFrameIndexName), index);
  WriteFileAtomic(JoinPath(ctx.stage_dir, "frames.tsv"), tsv);
  report->manifest.outputs["frames.tsv"] = Sha256Hex(tsv);
  const std::string ky = IntrinsicsYaml(out_k);
  WriteFileAtomic(JoinPath(ctx.stage_dir, "intrinsics.yaml"), ky);
  report->manifest.outputs["intrinsics.yaml"] = Sha256Hex(ky);
  report->manifest.counts["frames_with_reference_pose"] = static_cast<int64_t>(reference.size());
  std::remove(JoinPath(ctx.stage_dir, "reference.tum").c_str());  // never leave an older run's poses
  if (!reference.empty()) {  // frames without a pose (motion-capture gaps) are simply absent
    const std::string ref =
        FormatTumTrajectory(reference, "reference poses (ground truth) of the extracted frames, world_from_cam");
    WriteFileAtomic(JoinPath(ctx.stage_dir, "reference.tum"), ref);
    report->manifest.outputs["reference.tum"] = Sha256Hex(ref);
  }
  *with_reference = reference.size();
  return ok;
}

// Every listed frame extracted in parallel (extract(i) is frame i's result); an output I/O failure
// of any frame fails the stage once the others are done.
std::vector<FrameResult> ExtractAll(const StageContext& ctx, int n, const char* unit,
                                    const std::function<FrameResult(int)>& extract) {
  std::vector<FrameResult> results(n);
  std::vector<std::string> fatal(n);
  Progress progress(Identity(kStage).name + " " + ctx.session->name, n, unit, ctx.quiet);
  ParallelForEach(
      n,
      [&](int i) {
        try {
          results[i] = extract(i);
        } catch (const MemoryBudgetError&) {
          throw;                             // as it is: ParallelForEach rethrows it after the loop
        } catch (const std::exception& e) {  // output I/O failure: fatal for the stage
          fatal[i] = e.what();
        }
        progress.Tick();
      },
      ctx.stage_dir);
  progress.Done();
  for (const auto& f : fatal)
    if (!f.empty()) throw OutputError(ctx.stage_dir, "cannot write extracted frames: " + f);
  return results;
}

// The scans' own odometry (uos .pose), re-based on the first scan, for the ok frames that have it:
// align_pairs' initial guess where the features give none. Absent when no scan has one.
void WriteSensorOdometry(const std::string& dir, const std::vector<FrameRecord>& frames,
                         const std::vector<FrameResult>& results, StageReport* report) {
  std::vector<StampedPose> odometry;
  for (size_t i = 0; i < frames.size(); ++i)
    if (results[i].entry.ok() && frames[i].odometry_world_from_cam)
      odometry.push_back({results[i].entry.timestamp_ns * 1e-9, *frames[i].odometry_world_from_cam});
  std::remove(JoinPath(dir, kSensorOdometryName).c_str());  // never leave an older run's poses
  if (odometry.empty()) return;
  const std::string text =
      FormatTumTrajectory(odometry, "the scans' odometry (not ground truth), world_from_scan, first scan = world");
  WriteFileAtomic(JoinPath(dir, kSensorOdometryName), text);
  report->manifest.outputs[kSensorOdometryName] = Sha256Hex(text);
}

StageReport ExecuteLaser(const StageContext& ctx, const Selection& sel, const ExtractFramesOptions& o,
                         std::chrono::steady_clock::time_point t0) {
  const SessionSpec& s = *ctx.session;
  StageReport report;
  MakeDirs(JoinPath(ctx.stage_dir, "color"));
  MakeDirs(JoinPath(ctx.stage_dir, "depth"));
  MakeDirs(JoinPath(ctx.stage_dir, "laser"));
  const auto& frames = sel.source.frames;
  const int n = static_cast<int>(frames.size());
  std::vector<cv::Size> sizes(n);
  std::vector<FrameResult> results = ExtractAll(
      ctx, n, "scans", [&](int i) { return ExtractLaserOne(frames[i], sel, s.laser, ctx.stage_dir, &sizes[i]); });
  // One image size per session (the index has one intrinsics): a scan of another size fails.
  cv::Size size;
  for (int i = 0; i < n; ++i)
    if (results[i].entry.ok()) {
      if (size.area() == 0) size = sizes[i];
      if (sizes[i] != size) {
        results[i].entry.status = FrameStatus::kSizeMismatch;
        results[i].detail = fmt::format("{}: range image {}x{}, the session's first is {}x{}", frames[i].scan_path,
                                        sizes[i].width, sizes[i].height, size.width, size.height);
      }
    }
  Intrinsics k;  // nominal: laser frames carry their geometry in the points and beams
  k.width = std::max(size.width, 1);
  k.height = std::max(size.height, 1);
  k.fx = k.fy = 1.0;
  k.cx = 0.5 * (k.width - 1);
  k.cy = 0.5 * (k.height - 1);
  size_t with_reference = 0;
  const int64_t ok = WriteFrameTables(ctx, k, results, &report, &with_reference);
  WriteSensorOdometry(ctx.stage_dir, frames, results, &report);
  const std::string ly = LaserYaml(s, size);
  WriteFileAtomic(JoinPath(ctx.stage_dir, "laser.yaml"), ly);
  report.manifest.outputs["laser.yaml"] = Sha256Hex(ly);
  report.manifest.counts["frames"] = ok;
  report.manifest.counts["frames_listed"] = n;
  report.manifest.timings_s["extract"] = SecondsSince(t0);
  report.summary = fmt::format("{}/{} laser frames, {} {}x{}{}", ok, n, s.laser.layout, size.width, size.height,
                               with_reference == 0 ? "" : fmt::format(", {} with reference poses", with_reference));
  FailAboveFraction(static_cast<int64_t>(report.failures.size()), n, o.max_failed_fraction, "frames", &report);
  if (ok == 0 && report.status != StageStatus::kFailed) {
    report.status = StageStatus::kFailed;
    report.summary += "; no scan could be read";
  }
  return report;
}

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  const JobSpec& job = *ctx.job;
  const SessionSpec& s = *ctx.session;
  const ExtractFramesOptions o = ExtractFramesOptionsFromJob(job);
  StageReport report;
  const auto t0 = std::chrono::steady_clock::now();
  if (s.source == SourceType::kSynthetic && EnsureSyntheticFolder(job, s))
    report.manifest.timings_s["render_synthetic"] = SecondsSince(t0);
  if (s.source == SourceType::kSyntheticLaser && EnsureSyntheticLaserFolder(job, s))
    report.manifest.timings_s["render_synthetic_laser"] = SecondsSince(t0);
  Selection sel = Select(job, s, o);
  if (sel.source.laser) return ExecuteLaser(ctx, sel, o, t0);
  if (const std::string f = DepthRegistrationFile(ctx); !f.empty()) {
    sel.registration = ReadDepthRegistration(f);
    sel.intrinsics = sel.registration->colour_camera;
  }
  const bool undistort =
      o.undistort == UndistortMode::kOn || (o.undistort == UndistortMode::kAuto && sel.intrinsics.HasDistortion());
  Intrinsics out_k = sel.intrinsics;
  cv::Mat map1, map2;
  if (undistort) {
    UndistortMaps(sel.intrinsics, &map1, &map2);
    out_k.distortion = {0, 0, 0, 0, 0};
  }
  MakeDirs(JoinPath(ctx.stage_dir, "color"));
  MakeDirs(JoinPath(ctx.stage_dir, "depth"));
  const auto& frames = sel.source.frames;
  const int n = static_cast<int>(frames.size());
  std::vector<FrameResult> results = ExtractAll(
      ctx, n, "frames", [&](int i) { return ExtractOne(frames[i], sel, o, undistort, map1, map2, ctx.stage_dir); });
  size_t with_reference = 0;
  const int64_t ok = WriteFrameTables(ctx, out_k, results, &report, &with_reference);
  report.manifest.counts["frames"] = ok;
  report.manifest.counts["frames_listed"] = n;
  report.manifest.counts["undistorted"] = undistort ? 1 : 0;
  report.manifest.timings_s["extract"] = SecondsSince(t0);
  std::ostringstream sum;
  sum << ok << "/" << n << " frames, " << out_k.width << "x" << out_k.height << (undistort ? ", undistorted" : "")
      << (with_reference == 0 ? "" : ", " + std::to_string(with_reference) + " with reference poses");
  report.summary = sum.str();
  FailAboveFraction(static_cast<int64_t>(report.failures.size()), n, o.max_failed_fraction, "frames", &report);
  if (ok == 0 && report.status != StageStatus::kFailed) {
    report.status = StageStatus::kFailed;
    report.summary += "; no frame could be read";
  }
  return report;
}

}  // namespace

void ExtractFramesOptions::Check() const {
  if (max_depth_m <= min_depth_m)
    throw ConfigError("max_depth_m (" + std::to_string(max_depth_m) + ") must exceed min_depth_m (" +
                          std::to_string(min_depth_m) + ")",
                      "stages.extract_frames.max_depth_m");
}

ExtractFramesOptions ExtractFramesOptionsFromJob(const JobSpec& job) {
  return StageOptionsFromJob<ExtractFramesOptions>(job, StageId::kExtractFrames);
}

const StageDef& ExtractFramesStage() {
  static const StageDef def = [] {
    // frames/3: depth EXRs in channel "Y" (was "Z") with units and frame attributes (io/exr_depth.h).
    StageDef d = MakeStageDef(StageId::kExtractFrames, "frames/3",
                              "recorded or synthetic session -> colour PNG, depth EXR (m), intrinsics, reference poses",
                              {}, ExtractFramesOptionsFromJob);
    d.plan = Plan;
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
