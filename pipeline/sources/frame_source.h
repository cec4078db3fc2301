// Frame sources: turn a recorded session folder into a list of frames (paths, timestamps,
// reference poses) plus the camera. Pixels are loaded on demand by LoadColor / LoadDepthMetres.
//
// Supported layouts (DESIGN.md "sessions[].source"):
//  - "tum":        rgb.txt + depth.txt associated by timestamp (or associations.txt), optional
//                  groundtruth.txt (camera-to-world, attached by nearest timestamp), optional
//                  intrinsics.txt ("fx fy cx cy width height [k1 k2 p1 p2 k3]") written by the
//                  synthetic source. ICL-NUIM TUM-format folders load the same way.
//  - "sevenscenes": frames/frame-NNNNNN.{color.(png|jpg),depth.png,pose.txt} (or the same names at
//                  the root), camera-intrinsics.txt (3x3 K).
//  - "open3d":     color/, depth/ (sorted by name), optional camera json (Open3D pinhole JSON,
//                  column-major intrinsic_matrix), optional trajectory.log (Redwood .log format).
//  - "synthetic":  rendered into a TUM folder first (sources/synthetic.h), then read as "tum".
// Timestamps: int64 nanoseconds. Poses: world_from_cam (camera-to-world), metres.
// All functions throw InputError naming the file on a missing or malformed input. Thread safe.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"

namespace recon {

struct FrameRecord {
  frame_id_t id = 0;                      // dense index in the listed order (after range/stride)
  timestamp_ns_t timestamp_ns = 0;        // colour image timestamp
  timestamp_ns_t depth_timestamp_ns = 0;  // depth image timestamp; 0 = unknown (taken as the colour's)
  std::string color_path;                 // absolute or relative to the process cwd
  std::string depth_path;
  std::optional<Rigid3d> world_from_cam;  // reference pose, when the source has ground truth
  // Laser sources (laser_scan.h): the scan file (colour and depth paths empty) and the odometry
  // pose the source ships (uos .pose), both sensor-to-world, metres.
  std::string scan_path;
  std::optional<Rigid3d> odometry_world_from_cam;
};

struct SessionSource {
  std::string type;                      // "tum", "sevenscenes", "open3d"
  std::string root;                      // session folder
  std::optional<Intrinsics> intrinsics;  // as given by the source files, when they give one
  double depth_scale = 5000.0;           // raw depth units per metre (TUM 5000, 7-Scenes/Open3D 1000)
  std::vector<FrameRecord> frames;       // in capture order
  bool has_ground_truth = false;         // some frames have world_from_cam (motion capture can have gaps)
  bool laser = false;                    // frames are 3-D scans (FrameRecord::scan_path): uos, clouds, points
};

struct SourceOptions {
  double association_max_dt_s = 0.02;  // TUM rgb<->depth and frame<->groundtruth tolerance, s
};

SessionSource OpenTumFolder(const std::string& root, const SourceOptions& opts = {});
SessionSource OpenSevenScenesFolder(const std::string& root, const SourceOptions& opts = {});
SessionSource OpenOpen3dFolder(const std::string& root, const SourceOptions& opts = {});
// Dispatch on type ("tum" | "sevenscenes" | "open3d", and the laser sources of laser_scan.h: "uos"
// (alias "uos_scans") | "clouds" | "points"); throws ConfigError on an unknown type.
SessionSource OpenSession(const std::string& type, const std::string& root, const SourceOptions& opts = {});

// Regular files of dir sorted by name (empty when dir is missing).
std::vector<std::string> SortedFiles(const std::string& dir);

// Colour as CV_8UC3 BGR; throws InputError when missing or undecodable. The pipeline's one colour
// reader, ReadColorImage (pipeline/io/color_image.h), under the sources' name.
cv::Mat LoadColor(const std::string& path);
// Depth as CV_32FC1 metres (raw / depth_scale), 0 = invalid; accepts 16-bit PNG or float EXR.
cv::Mat LoadDepthMetres(const std::string& path, double depth_scale);

// The TUM benchmark's published intrinsics when the folder name names the camera
// ("freiburg1"/"fr1", 2, 3); nullopt otherwise. freiburg1/2 include their distortion.
std::optional<Intrinsics> TumIntrinsicsFromFolderName(const std::string& root);

// TUM association rule (associate.py): greedy by smallest |dt|, each stamp used once, |dt| <= max_dt.
// Returns index pairs (a, b) sorted by a.
std::vector<std::pair<size_t, size_t>> AssociateTimestamps(const std::vector<double>& a, const std::vector<double>& b,
                                                           double max_dt_s);

}  // namespace recon
