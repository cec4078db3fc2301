#include "pipeline/sources/camera_lidar.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "pipeline/core/error.h"

namespace recon {
namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::map<std::string, std::string> ListByStem(const fs::path& dir, const std::vector<std::string>& exts) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir.string(), "folder not found (camera_lidar needs it)");
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string ext = Lower(e.path().extension().string());
    if (std::find(exts.begin(), exts.end(), ext) == exts.end()) continue;
    const std::string stem = e.path().stem().string();
    if (out.count(stem)) throw InputError(e.path().string(), "a second file with stem '" + stem + "'");
    out[stem] = e.path().string();
  }
  return out;
}

}  // namespace

std::vector<CameraLidarFrame> ListCameraLidarFolder(const std::string& root) {
  const auto images = ListByStem(fs::path(root) / "images", {".png", ".jpg", ".jpeg"});
  const auto clouds = ListByStem(fs::path(root) / "clouds", {".pcd", ".ply", ".bin", ".xyz", ".txt"});
  std::vector<CameraLidarFrame> frames;
  for (const auto& [stem, img] : images) {
    auto it = clouds.find(stem);
    if (it == clouds.end()) throw InputError(img, "no cloud with stem '" + stem + "' in clouds/");
    frames.push_back({stem, img, it->second});
  }
  for (const auto& [stem, cloud] : clouds)
    if (!images.count(stem)) throw InputError(cloud, "no image with stem '" + stem + "' in images/");
  if (frames.empty()) throw InputError(root, "camera_lidar folder holds no image/cloud pair");
  return frames;
}

}  // namespace recon
