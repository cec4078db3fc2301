// camera_lidar sessions (issue 19): a rig folder with path/images/<stem>.png|.jpg and
// path/clouds/<stem>.pcd|.ply|.bin|.xyz|.txt (read by laser_scan.h ReadLaserScan), paired by stem.
// Frames are sorted by stem; a stem with only an image or only a cloud is an InputError naming it.
#pragma once

#include <string>
#include <vector>

namespace recon {

struct CameraLidarFrame {
  std::string stem;
  std::string image_path;
  std::string cloud_path;
};

// Throws InputError naming the folder when images/ or clouds/ is missing or holds no frame, or
// naming the unpaired file.
std::vector<CameraLidarFrame> ListCameraLidarFolder(const std::string& root);

}  // namespace recon
