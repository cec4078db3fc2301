#include "stages/calibrate_extrinsics/calibrate_extrinsics.h"

#include <fmt/format.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pipeline/calib/calibration_artifacts.h"
#include "pipeline/calib/calibration_file.h"
#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/camera_lidar.h"
#include "pipeline/sources/laser_scan.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kCalibrateExtrinsics;

// The camera and the initial extrinsic of a session: the job's own keys first, then the calibration file.
struct RigStart {
  Intrinsics camera;
  Eigen::Matrix4d camera_from_lidar = Eigen::Matrix4d::Identity();
};

void RequireRig(const JobSpec& job, const SessionSpec& s) {
  if (s.source != SourceType::kCameraLidar)
    throw ConfigError(
        "calibrate_extrinsics calibrates camera_lidar sessions only (colour_from_depth of RGB-D "
        "sessions is not implemented); leave the stage out of this job or run it with --session",
        "sessions." + s.name + ".source", job.file, s.line);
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

StagePlan Plan(const StageContext& ctx) {
  const JobSpec& job = *ctx.job;
  const SessionSpec& s = *ctx.session;
  RequireRig(job, s);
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
  // Pictures of frames an earlier run used must not stay behind (the manifest lists the folder's files).
  for (const auto& e : std::filesystem::directory_iterator(ctx.stage_dir)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name != kManifestName && name.size() > 4 && name.substr(name.size() - 4) == ".jpg")
      std::filesystem::remove(e.path());
  }
  WriteCalibrationArtifacts(ctx.stage_dir, r, frames);
  // Every file the artifact writer produced (it names them; the manifest digests them).
  for (const auto& e : std::filesystem::directory_iterator(ctx.stage_dir)) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || IsTempFileName(name) || name == kManifestName) continue;
    report.manifest.outputs[name] = Sha256File(e.path().string());
  }
  report.manifest.counts["frames"] = static_cast<int64_t>(frames.size());
  report.manifest.counts["residuals"] = r.residuals;
  report.manifest.counts["warnings"] = static_cast<int64_t>(r.warnings.size());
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
    StageDef d = MakeStageDef(kStage, "calibration/1",
                              "camera_lidar rig -> camera_from_lidar extrinsic (edges or Dahinden's paper method)", {},
                              CalibrateExtrinsicsOptionsFromJob);
    d.plan = Plan;
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
