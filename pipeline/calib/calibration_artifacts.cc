#include "pipeline/calib/calibration_artifacts.h"

#include <yaml-cpp/yaml.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/file_util.h"

namespace recon {
namespace {

void EmitMatrix(YAML::Emitter* e, const char* key, const Eigen::Matrix4d& T) {
  *e << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) *e << T(r, c);
  *e << YAML::EndSeq;
}

void WriteJpeg(const std::string& path, const cv::Mat& img) {
  std::vector<uint8_t> buf;
  cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, 90});
  WriteFileAtomic(path, buf.data(), buf.size());
}

void EmitCamera(YAML::Emitter* e, const char* key, const Intrinsics& k) {
  *e << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginMap;
  *e << YAML::Key << "fx" << YAML::Value << k.fx << YAML::Key << "fy" << YAML::Value << k.fy;
  *e << YAML::Key << "cx" << YAML::Value << k.cx << YAML::Key << "cy" << YAML::Value << k.cy;
  *e << YAML::Key << "width" << YAML::Value << k.width << YAML::Key << "height" << YAML::Value << k.height;
  *e << YAML::EndMap;
}

}  // namespace

std::string CalibrationYaml(const CalibrationResult& r, const Intrinsics* depth_camera,
                            const Intrinsics* colour_camera) {
  YAML::Emitter e;
  e.SetDoublePrecision(10);
  e << YAML::BeginMap;
  e << YAML::Key << "method" << YAML::Value << r.method;
  e << YAML::Key << "converged" << YAML::Value << r.converged;
  e << YAML::Key << "status" << YAML::Value << r.status;
  const bool rgbd = depth_camera != nullptr;
  EmitMatrix(&e, rgbd ? "colour_from_depth" : "camera_from_lidar", r.camera_from_lidar);
  EmitMatrix(&e, rgbd ? "initial_colour_from_depth" : "initial_camera_from_lidar", r.initial);
  if (rgbd) {
    EmitCamera(&e, "colour_camera", *colour_camera);
    EmitCamera(&e, "depth_camera", *depth_camera);
  }
  if (r.focal_estimated) {
    e << YAML::Key << "focal_scale" << YAML::Value << r.focal_scale;
    e << YAML::Key << "focal_scale_stddev" << YAML::Value << r.focal_scale_stddev;
  }
  e << YAML::Key << "stddev" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "rotation_deg" << YAML::Value << YAML::Flow << YAML::BeginSeq << r.stddev[0] << r.stddev[1]
    << r.stddev[2] << YAML::EndSeq;
  e << YAML::Key << "translation_m" << YAML::Value << YAML::Flow << YAML::BeginSeq << r.stddev[3] << r.stddev[4]
    << r.stddev[5] << YAML::EndSeq;
  e << YAML::EndMap;
  e << YAML::Key << "constraint_ratios" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (double v : r.constraint_ratios) e << v;
  e << YAML::EndSeq;
  e << YAML::Key << "residuals" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "count" << YAML::Value << r.residuals;
  e << YAML::Key << "rms_px" << YAML::Value << r.rms_residual_px;
  e << YAML::EndMap;
  e << YAML::Key << "warnings" << YAML::Value << YAML::BeginSeq;
  for (const auto& w : r.warnings) e << w;
  e << YAML::EndSeq;
  e << YAML::Key << "frames" << YAML::Value << YAML::BeginSeq;
  for (const auto& f : r.frames) {
    e << YAML::BeginMap;
    e << YAML::Key << "name" << YAML::Value << f.name;
    e << YAML::Key << "laser_edges_in_view" << YAML::Value << f.laser_edges_in_view;
    e << YAML::Key << "initial_mean_distance_px" << YAML::Value << f.initial_mean_distance_px;
    e << YAML::Key << "final_mean_distance_px" << YAML::Value << f.final_mean_distance_px;
    e << YAML::Key << "inlier_share" << YAML::Value << f.inlier_share;
    e << YAML::Key << "alone_rotation_deg" << YAML::Value << f.alone_rotation_deg;
    e << YAML::Key << "alone_translation_m" << YAML::Value << f.alone_translation_m;
    e << YAML::EndMap;
  }
  e << YAML::EndSeq;
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

void WriteCalibrationArtifacts(const std::string& dir, const CalibrationResult& r,
                               const std::vector<CalibrationFrame>& frames) {
  MakeDirs(dir);
  for (size_t i = 0; i < frames.size(); ++i) {
    const CalibrationFrame& f = frames[i];
    cv::Mat a = DrawProjection(f, r.initial), b = DrawProjection(f, r.camera_from_lidar), both;
    cv::putText(a, "initial", {10, 30}, cv::FONT_HERSHEY_SIMPLEX, 1.0, {255, 255, 255}, 2);
    cv::putText(b, "estimated (" + r.method + ")", {10, 30}, cv::FONT_HERSHEY_SIMPLEX, 1.0, {255, 255, 255}, 2);
    cv::hconcat(a, b, both);
    WriteJpeg(JoinPath(dir, "projection_" + f.name + ".jpg"), both);
    if (i < r.frames.size()) WriteJpeg(JoinPath(dir, "matches_" + f.name + ".jpg"), DrawMatches(f, r.frames[i]));
  }
  WriteFileAtomic(JoinPath(dir, "extrinsics.yaml"), CalibrationYaml(r));
}

void WriteDepthCalibrationArtifacts(const std::string& dir, const CalibrationResult& r,
                                    const std::vector<CalibrationFrame>& frames, const Intrinsics& depth_camera) {
  MakeDirs(dir);
  for (const CalibrationFrame& f : frames) {
    cv::Mat a = DrawEdgeAlignment(f, r.initial), b = DrawEdgeAlignment(f, r.camera_from_lidar, r.focal_scale), both;
    cv::putText(a, "initial", {10, 30}, cv::FONT_HERSHEY_SIMPLEX, 1.0, {255, 255, 255}, 2);
    cv::putText(b, "estimated (" + r.method + ")", {10, 30}, cv::FONT_HERSHEY_SIMPLEX, 1.0, {255, 255, 255}, 2);
    cv::hconcat(a, b, both);
    WriteJpeg(JoinPath(dir, "edges_" + f.name + ".jpg"), both);
  }
  Intrinsics colour = frames.empty() ? depth_camera : frames.front().camera;
  colour.fx *= r.focal_scale;
  colour.fy *= r.focal_scale;
  WriteFileAtomic(JoinPath(dir, "extrinsics.yaml"), CalibrationYaml(r, &depth_camera, &colour));
}

}  // namespace recon
