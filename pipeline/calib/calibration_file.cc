#include "pipeline/calib/calibration_file.h"

#include <Eigen/Dense>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "pipeline/core/error.h"

namespace recon {
namespace {

struct KeyLine {
  std::vector<double> values;
  int line = 0;
};

std::map<std::string, KeyLine> ReadKeyLines(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open the calibration file");
  std::map<std::string, KeyLine> out;
  std::string text;
  int line_no = 0;
  while (std::getline(in, text)) {
    ++line_no;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    if (text.find_first_not_of(" \t") == std::string::npos) continue;
    const size_t colon = text.find(':');
    if (colon == std::string::npos || colon == 0)
      throw InputError(path, "line " + std::to_string(line_no) + ": expected 'KEY: numbers'");
    std::string key = text.substr(0, colon);
    key.erase(key.find_last_not_of(" \t") + 1);
    key.erase(0, key.find_first_not_of(" \t"));
    std::istringstream ss(text.substr(colon + 1));
    KeyLine kl;
    kl.line = line_no;
    std::string tok;
    while (ss >> tok) {
      size_t used = 0;
      double v = 0;
      try {
        v = std::stod(tok, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != tok.size())
        throw InputError(path, "line " + std::to_string(line_no) + ": '" + tok + "' is not a number (key " + key + ")");
      kl.values.push_back(v);
    }
    out[key] = kl;
  }
  return out;
}

const KeyLine& Need(const std::map<std::string, KeyLine>& m, const std::string& key, size_t count,
                    const std::string& path, size_t count_alt = 0) {
  auto it = m.find(key);
  if (it == m.end()) throw InputError(path, "missing key '" + key + "'");
  const size_t n = it->second.values.size();
  if (n != count && (count_alt == 0 || n != count_alt))
    throw InputError(path, "line " + std::to_string(it->second.line) + ": key " + key + " has " + std::to_string(n) +
                               " numbers, expected " + std::to_string(count) +
                               (count_alt ? " or " + std::to_string(count_alt) : ""));
  return it->second;
}

Eigen::Matrix3d Mat3(const std::vector<double>& v) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = v[3 * r + c];
  return m;
}

Eigen::Matrix4d Rigid34(const KeyLine& kl, const std::string& key, const std::string& path) {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) t(r, c) = kl.values[4 * r + c];
  const Eigen::Matrix3d R = t.topLeftCorner<3, 3>();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0)
    throw InputError(path, "line " + std::to_string(kl.line) + ": key " + key + " is not a rigid transform");
  return t;
}

}  // namespace

RigCalibration ReadRigCalibrationFile(const std::string& path) {
  const auto m = ReadKeyLines(path);
  RigCalibration out;
  out.camera.width = out.camera.height = 0;
  if (m.count("Tr_velo_to_cam") || m.count("P2")) {
    out.format = "kitti";
    const KeyLine& p2 = Need(m, "P2", 12, path);
    const KeyLine& r0 = Need(m, "R0_rect", 9, path);
    const KeyLine& tr = Need(m, "Tr_velo_to_cam", 12, path);
    Eigen::Matrix<double, 3, 4> P;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) P(r, c) = p2.values[4 * r + c];
    const Eigen::Matrix3d K = P.leftCols<3>();
    if (K(0, 0) <= 0 || K(1, 1) <= 0 || std::abs(K(1, 0)) > 1e-9 || std::abs(K(2, 0)) > 1e-9 ||
        std::abs(K(2, 1)) > 1e-9 || std::abs(K(2, 2) - 1) > 1e-9)
      throw InputError(path, "line " + std::to_string(p2.line) + ": P2 is not K [I | t] with an upper-triangular K");
    out.camera.fx = K(0, 0);
    out.camera.fy = K(1, 1);
    out.camera.cx = K(0, 2);
    out.camera.cy = K(1, 2);
    Eigen::Matrix4d rect = Eigen::Matrix4d::Identity();
    rect.topLeftCorner<3, 3>() = Mat3(r0.values);
    const Eigen::Matrix3d R0 = rect.topLeftCorner<3, 3>();
    if ((R0 * R0.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
      throw InputError(path, "line " + std::to_string(r0.line) + ": R0_rect is not a rotation");
    Eigen::Matrix4d offset = Eigen::Matrix4d::Identity();
    offset.topRightCorner<3, 1>() = K.inverse() * P.col(3);
    out.camera_from_lidar = offset * rect * Rigid34(tr, "Tr_velo_to_cam", path);
    return out;
  }
  if (m.count("K") || m.count("T")) {
    out.format = "pjlab";
    const KeyLine& k = Need(m, "K", 9, path);
    const Eigen::Matrix3d K = Mat3(k.values);
    if (K(0, 0) <= 0 || K(1, 1) <= 0 || std::abs(K(2, 2) - 1) > 1e-9)
      throw InputError(path, "line " + std::to_string(k.line) + ": K is not a camera matrix");
    out.camera.fx = K(0, 0);
    out.camera.fy = K(1, 1);
    out.camera.cx = K(0, 2);
    out.camera.cy = K(1, 2);
    if (m.count("D")) {
      const KeyLine& d = Need(m, "D", 4, path, 5);
      for (size_t i = 0; i < d.values.size(); ++i) out.camera.distortion[i] = d.values[i];
    }
    out.camera_from_lidar = Rigid34(Need(m, "T", 12, path), "T", path);
    return out;
  }
  throw InputError(path, "neither a KITTI calib file (P2, R0_rect, Tr_velo_to_cam) nor a calib.txt (K, D, T)");
}

Eigen::Matrix<double, 3, 4> ReadKittiVeloToImage2(const std::string& path) {
  const auto m = ReadKeyLines(path);
  const KeyLine& p2 = Need(m, "P2", 12, path);
  const KeyLine& r0 = Need(m, "R0_rect", 9, path);
  const KeyLine& tr = Need(m, "Tr_velo_to_cam", 12, path);
  Eigen::Matrix<double, 3, 4> P;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) P(r, c) = p2.values[4 * r + c];
  Eigen::Matrix4d rect = Eigen::Matrix4d::Identity(), T = Eigen::Matrix4d::Identity();
  rect.topLeftCorner<3, 3>() = Mat3(r0.values);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = tr.values[4 * r + c];
  return P * rect * T;
}

}  // namespace recon
