#include "stages/calibrate_extrinsics/calibrate_extrinsics.h"

#include <fmt/format.h>

#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pipeline/calib/calibration_artifacts.h"
#include "pipeline/calib/calibration_file.h"
#include "pipeline/calib/depth_registration.h"
#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/camera_lidar.h"
#include "pipeline/sources/frame_source.h"
#include "pipeline/sources/synthetic.h"
#include "pipeline/sources/synthetic_session.h"
#include "pipeline/sources/laser_scan.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kCalibrateExtrinsics;

// The camera and the initial extrinsic of a session: the job's own keys first, then the calibration file.
struct RigStart {
  Intrinsics camera;
  Eigen::Matrix4d camera_from_lidar = Eigen::Matrix4d::Identity();
};

bool IsRgbd(const SessionSpec& s) { return s.camera.depth_registration == "estimated"; }

void RequireRig(const JobSpec& job, const SessionSpec& s) {
  if (s.source != SourceType::kCameraLidar && !IsRgbd(s))
    throw ConfigError(
        "calibrate_extrinsics calibrates camera_lidar sessions and RGB-D sessions with camera.depth_registration: "
        "estimated; leave the stage out of this job, run it with --session, or set that key",
        "sessions." + s.name + ".source", job.file, s.line);
}

// RGB-D: the session's frames the calibration uses (depth_frames of them, evenly spaced over the selected ones)
// and its camera (the depth camera's intrinsics: the job's block, else the source's).
struct RgbdSelection {
  std::vector<FrameRecord> frames;
  Intrinsics depth_camera;
  double depth_scale = 5000;
};

RgbdSelection SelectRgbd(const JobSpec& job, const SessionSpec& s, const ExtrinsicCalibrationOptions& o) {
  if (s.source == SourceType::kSynthetic) EnsureSyntheticFolder(job, s);
  const std::string type = s.source == SourceType::kSynthetic ? "tum" : SourceName(s.source);
  const SessionSource src = OpenSession(type, s.path);
  if (src.laser) throw ConfigError("laser sessions have no colour camera", "sessions." + s.name + ".camera", job.file);
  RgbdSelection sel;
  const int n = static_cast<int>(src.frames.size());
  const int last = s.frames.last < 0 ? n - 1 : std::min(s.frames.last, n - 1);
  std::vector<int> listed;
  for (int i = s.frames.first; i <= last; i += s.frames.stride) listed.push_back(i);
  if (listed.empty()) throw InputError(s.path, "no frames selected (source lists " + std::to_string(n) + ")");
  const int k = std::min<int>(o.depth_frames, static_cast<int>(listed.size()));
  for (int j = 0; j < k; ++j) {
    const size_t at = k == 1 ? 0 : static_cast<size_t>(std::llround(double(j) * double(listed.size() - 1) / (k - 1)));
    sel.frames.push_back(src.frames[listed[at]]);
  }
  if (!s.camera.from_source) {
    sel.depth_camera = s.camera.intrinsics;
  } else if (src.intrinsics) {
    sel.depth_camera = *src.intrinsics;
  } else if (auto tum = TumIntrinsicsFromFolderName(src.root)) {
    sel.depth_camera = *tum;
  } else {
    throw ConfigError("the source gives no intrinsics: set camera {fx, fy, cx, cy, width, height}",
                      "sessions." + s.name + ".camera", job.file, s.line);
  }
  sel.depth_scale = s.depth_scale > 0 ? s.depth_scale : src.depth_scale;
  return sel;
}

RigStart ResolveRig(const JobSpec& job, const SessionSpec& s) {
  RequireRig(job, s);
  RigStart r;
  std::optional<RigCalibration> file;
  if (!s.calibration_file.empty()) file = ReadRigCalibrationFile(s.calibration_file);
  if (!s.camera.from_source) {
    r.camera = s.camera.intrinsics;
  } else {
    RECON_CHECK(file.has_value());  // the job loader requires a camera block or a calibration file
    r.camera = file->camera;
  }
  if (s.camera_from_lidar.size() == 16) {
    for (int i = 0; i < 16; ++i) r.camera_from_lidar(i / 4, i % 4) = s.camera_from_lidar[i];
  } else {
    RECON_CHECK(file.has_value());
    r.camera_from_lidar = file->camera_from_lidar;
  }
  return r;
}

// Writes the artifacts (write()) after removing the pictures of an earlier run (the manifest lists the folder's
// files), then digests every file written and counts frames, residuals and warnings.
void WriteArtifacts(const StageContext& ctx, const CalibrationResult& r, const std::vector<CalibrationFrame>& frames,
                    const std::function<void()>& write, StageReport* report) {
  for (const auto& e : std::filesystem::directory_iterator(ctx.stage_dir)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name != kManifestName && name.size() > 4 && name.substr(name.size() - 4) == ".jpg")
      std::filesystem::remove(e.path());
  }
  write();
  for (const auto& e : std::filesystem::directory_iterator(ctx.stage_dir)) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || IsTempFileName(name) || name == kManifestName) continue;
    report->manifest.outputs[name] = Sha256File(e.path().string());
  }
  report->manifest.counts["frames"] = static_cast<int64_t>(frames.size());
  report->manifest.counts["residuals"] = r.residuals;
  report->manifest.counts["warnings"] = static_cast<int64_t>(r.warnings.size());
}

StagePlan PlanRgbd(const StageContext& ctx) {
  const JobSpec& job = *ctx.job;
  const SessionSpec& s = *ctx.session;
  ExtrinsicCalibrationOptions o = CalibrateExtrinsicsOptionsFromJob(job);
  StagePlan p;
  p.config_hash = ConfigHash(Identity(kStage).name, OptionsToYaml(o) + "\nrgbd: colour_from_depth", s);
  if (s.source == SourceType::kSynthetic) {  // rendered from the options (in the config hash)
    p.inputs["source"] = "synthetic renderer revision " + std::to_string(kSyntheticRendererRevision);
    return p;
  }
  Sha256 h;
  for (const FrameRecord& f : SelectRgbd(job, s, o).frames)
    for (const std::string& path : {f.color_path, f.depth_path})
      h.Update(path + ' ' + std::to_string(FileSizeBytes(path)) + ' ' + std::to_string(FileMtimeNs(path)) + '\n');
  p.inputs["source"] = h.HexDigest();
  return p;
}

StageReport ExecuteRgbd(const StageContext& ctx) {
  const JobSpec& job = *ctx.job;
  const SessionSpec& s = *ctx.session;
  const ExtrinsicCalibrationOptions o = DepthSensorOptions(CalibrateExtrinsicsOptionsFromJob(job));
  const auto t0 = std::chrono::steady_clock::now();
  const RgbdSelection sel = SelectRgbd(job, s, o);
  std::vector<CalibrationFrame> frames;
  for (const FrameRecord& f : sel.frames) {
    const cv::Mat colour = LoadColor(f.color_path);
    const cv::Mat depth = LoadDepthMetres(f.depth_path, sel.depth_scale);
    const std::string name = fmt::format("{:06}", f.id);
    frames.push_back(PrepareDepthCalibrationFrame(name, colour, sel.depth_camera, depth, sel.depth_camera, o));
  }
  StageReport report;
  report.manifest.timings_s["prepare"] = SecondsSince(t0);
  const auto t1 = std::chrono::steady_clock::now();
  const CalibrationResult r = CalibrateExtrinsics(frames, Eigen::Matrix4d::Identity(), o);
  report.manifest.timings_s["calibrate"] = SecondsSince(t1);
  WriteArtifacts(
      ctx, r, frames, [&] { WriteDepthCalibrationArtifacts(ctx.stage_dir, r, frames, sel.depth_camera); }, &report);
  const Eigen::Vector3d t = r.camera_from_lidar.topRightCorner<3, 1>();
  report.summary = fmt::format(
      "colour_from_depth {} {} frames: {}rotation {:.3f} deg, translation ({:.4f}, {:.4f}, {:.4f}) m, colour focal "
      "{:.1f} px, rms {:.2f} px{}",
      r.method, frames.size(), r.converged ? "" : "NOT CONVERGED, ", RotationErrorDeg(r.camera_from_lidar, r.initial),
      t.x(), t.y(), t.z(), sel.depth_camera.fx * r.focal_scale, r.rms_residual_px,
      r.warnings.empty() ? "" : fmt::format(", {} warnings", r.warnings.size()));
  if (!r.converged) {
    report.status = StageStatus::kFailed;
    report.summary += " (" + r.status + ")";
  }
  return report;
}

StagePlan Plan(const StageContext& ctx) {
  const JobSpec& job = *ctx.job;
  const SessionSpec& s = *ctx.session;
  RequireRig(job, s);
  if (s.source != SourceType::kCameraLidar) return PlanRgbd(ctx);
  ExtrinsicCalibrationOptions o = CalibrateExtrinsicsOptionsFromJob(job);
  LaserImageOptions lo = s.laser;
  StagePlan p;
  p.config_hash = ConfigHash(Identity(kStage).name, OptionsToYaml(o) + "\nlaser:\n" + OptionsToYaml(lo), s);
  // Fingerprint of the rig's files (name, size, mtime), as extract_frames does for its sources.
  Sha256 h;
  std::vector<std::string> files;
  for (const CameraLidarFrame& f : ListCameraLidarFolder(s.path)) {
    files.push_back(f.image_path);
    files.push_back(f.cloud_path);
  }
  if (!s.calibration_file.empty()) files.push_back(s.calibration_file);
  for (const std::string& path : files)
    h.Update(path + ' ' + std::to_string(FileSizeBytes(path)) + ' ' + std::to_string(FileMtimeNs(path)) + '\n');
  p.inputs["source"] = h.HexDigest();
  return p;
}

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  const JobSpec& job = *ctx.job;
  const SessionSpec& s = *ctx.session;
  RequireRig(job, s);
  if (s.source != SourceType::kCameraLidar) return ExecuteRgbd(ctx);
  const ExtrinsicCalibrationOptions o = CalibrateExtrinsicsOptionsFromJob(job);
  const auto t0 = std::chrono::steady_clock::now();
  RigStart rig = ResolveRig(job, s);
  const std::vector<CameraLidarFrame> listed = ListCameraLidarFolder(s.path);
  std::vector<CalibrationFrame> frames;
  const int last = s.frames.last < 0 ? static_cast<int>(listed.size()) - 1
                                     : std::min(s.frames.last, static_cast<int>(listed.size()) - 1);
  for (int i = s.frames.first; i <= last; i += s.frames.stride) {
    const CameraLidarFrame& f = listed[i];
    const cv::Mat image = cv::imread(f.image_path, cv::IMREAD_COLOR);
    if (image.empty()) throw InputError(f.image_path, "not a readable PNG/JPEG image");
    if (rig.camera.width <= 0 || rig.camera.height <= 0) {  // calibration files carry no image size
      rig.camera.width = image.cols;
      rig.camera.height = image.rows;
    }
    if (image.cols != rig.camera.width || image.rows != rig.camera.height)
      throw InputError(f.image_path, fmt::format("image is {}x{}, the camera is {}x{}", image.cols, image.rows,
                                                 rig.camera.width, rig.camera.height));
    frames.push_back(PrepareCalibrationFrame(f.stem, image, rig.camera, ReadLaserScan(f.cloud_path), s.laser, o));
  }
  if (frames.empty())
    throw InputError(s.path, "no frames selected (folder lists " + std::to_string(listed.size()) +
                                 ", frames.first = " + std::to_string(s.frames.first) + ")");
  StageReport report;
  report.manifest.timings_s["prepare"] = SecondsSince(t0);
  const auto t1 = std::chrono::steady_clock::now();
  const CalibrationResult r = CalibrateExtrinsics(frames, rig.camera_from_lidar, o);
  report.manifest.timings_s["calibrate"] = SecondsSince(t1);
  WriteArtifacts(
      ctx, r, frames, [&] { WriteCalibrationArtifacts(ctx.stage_dir, r, frames); }, &report);
  report.summary =
      fmt::format("{} {} frames: {}moved {:.3f} deg {:.4f} m from the start, rms {:.2f} px{}", r.method, frames.size(),
                  r.converged ? "" : "NOT CONVERGED, ", RotationErrorDeg(r.camera_from_lidar, r.initial),
                  TranslationErrorM(r.camera_from_lidar, r.initial), r.rms_residual_px,
                  r.warnings.empty() ? "" : fmt::format(", {} warnings", r.warnings.size()));
  if (!r.converged) {
    report.status = StageStatus::kFailed;
    report.summary += " (" + r.status + ")";
  }
  return report;
}

}  // namespace

ExtrinsicCalibrationOptions CalibrateExtrinsicsOptionsFromJob(const JobSpec& job) {
  ExtrinsicCalibrationOptions o;
  const std::string key = "stages." + Identity(kStage).name;
  ReadOptions(job.StageNode(Identity(kStage).name), key, job.file, &o);
  o.Check(key + ".");
  return o;
}

const StageDef& CalibrateExtrinsicsStage() {
  static const StageDef def = [] {
    StageDef d =
        MakeStageDef(kStage, "calibration/1",
                     "camera_lidar rig -> camera_from_lidar; unregistered RGB-D -> colour_from_depth (edges or paper)",
                     {}, CalibrateExtrinsicsOptionsFromJob);
    d.plan = Plan;
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
