#include "pipeline/calib/depth_registration.h"

#include <yaml-cpp/yaml.h>

#include <Eigen/Dense>
#include <cmath>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

Intrinsics ReadCamera(const YAML::Node& n, const std::string& key, const std::string& path) {
  if (!n || !n.IsMap()) throw InputError(path, "missing " + key + " (not an RGB-D calibration)");
  Intrinsics k;
  try {
    k.fx = n["fx"].as<double>();
    k.fy = n["fy"].as<double>();
    k.cx = n["cx"].as<double>();
    k.cy = n["cy"].as<double>();
    k.width = n["width"].as<int>();
    k.height = n["height"].as<int>();
  } catch (const YAML::Exception& e) {
    throw InputError(path, key + ": " + e.what());
  }
  if (!(k.fx > 0) || !(k.fy > 0) || k.width <= 0 || k.height <= 0) throw InputError(path, key + ": not a camera");
  return k;
}

}  // namespace

DepthRegistration ReadDepthRegistration(const std::string& path) {
  if (!FileExists(path))
    throw InputError(path,
                     "not found: camera.depth_registration: estimated needs the calibrate_extrinsics stage's "
                     "result (run it first)");
  YAML::Node y;
  try {
    y = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw InputError(path, std::string("not YAML: ") + e.what());
  }
  DepthRegistration r;
  const YAML::Node m = y["colour_from_depth"];
  if (!m || !m.IsSequence() || m.size() != 16) throw InputError(path, "colour_from_depth: expected 16 numbers");
  if (!y["converged"] || !y["converged"].as<bool>())
    throw InputError(path, "the colour_from_depth estimate did not converge");
  for (int i = 0; i < 16; ++i) r.colour_from_depth(i / 4, i % 4) = m[i].as<double>();
  const Eigen::Matrix3d R = r.colour_from_depth.topLeftCorner<3, 3>();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0 ||
      r.colour_from_depth.row(3) != Eigen::RowVector4d(0, 0, 0, 1))
    throw InputError(path, "colour_from_depth is not a rigid transform");
  r.colour_camera = ReadCamera(y["colour_camera"], "colour_camera", path);
  r.depth_camera = ReadCamera(y["depth_camera"], "depth_camera", path);
  return r;
}

cv::Mat RegisterDepthToColour(const cv::Mat& depth_m, const DepthRegistration& r) {
  RECON_CHECK(depth_m.type() == CV_32FC1);
  const Intrinsics& kd = r.depth_camera;
  const Intrinsics& kc = r.colour_camera;
  cv::Mat out = cv::Mat::zeros(kc.height, kc.width, CV_32FC1);
  const Eigen::Matrix3d R = r.colour_from_depth.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = r.colour_from_depth.topRightCorner<3, 1>();
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      const float z = row[u];
      if (!(z > 0) || !std::isfinite(z)) continue;
      const Eigen::Vector3d q = R * kd.Backproject(u, v, z) + t;
      if (q.z() <= 0) continue;
      const Eigen::Vector2d px = kc.Project(q);
      const long cu = std::lround(px.x()), cv_ = std::lround(px.y());
      if (cu < 0 || cv_ < 0 || cu >= kc.width || cv_ >= kc.height) continue;
      float& dst = out.at<float>(static_cast<int>(cv_), static_cast<int>(cu));
      const float zc = static_cast<float>(q.z());
      if (dst == 0 || zc < dst) dst = zc;
    }
  }
  return out;
}

void RegisterDepthFrame(const DepthRegistration& r, cv::Mat* depth_m, Rigid3d* world_from_cam) {
  *depth_m = RegisterDepthToColour(*depth_m, r);
  if (world_from_cam) *world_from_cam = Rigid3d::FromMatrix(world_from_cam->ToMatrix() * r.colour_from_depth.inverse());
}

}  // namespace recon
