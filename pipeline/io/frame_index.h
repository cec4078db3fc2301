// 10_frames/frames.idx: the index of an extracted session (binary artifact "RCFRAMES", v1).
//
// Per frame: id, source timestamp (ns) of the colour image and (v2) of the depth image, status (0 = ok, else a
// FrameStatus reason code), the reference pose world_from_cam when the source has ground truth, the colour PNG and
// depth EXR file names relative to the stage folder with their SHA-256 (the frame's content digest that the feature
// cache keys on), and depth statistics. The header block holds the intrinsics of the extracted (undistorted) images and
// (v2) the session's sensor timing and noise (core/sensor.h); depth in the EXR files is metres, registered to colour.
// Pose record layout: tx ty tz qx qy qz qw (float64, quaternion scalar last).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/frame.h"
#include "pipeline/core/sensor.h"
#include "pipeline/core/types.h"

namespace recon {

enum class FrameStatus : uint8_t {
  kOk = 0,
  kMissingColor = 1,
  kMissingDepth = 2,
  kCorruptColor = 3,
  kCorruptDepth = 4,
  kNoValidDepth = 5,  // every depth pixel invalid (0, NaN or outside the depth range)
  kSizeMismatch = 6,  // colour and depth sizes differ
};
const char* ToString(FrameStatus s);

struct FrameEntry {
  frame_id_t id = 0;
  timestamp_ns_t timestamp_ns = 0;        // colour image timestamp (the frame's time)
  timestamp_ns_t depth_timestamp_ns = 0;  // depth image timestamp (= timestamp_ns when the source has none)
  FrameStatus status = FrameStatus::kOk;
  bool has_pose = false;
  Rigid3d world_from_cam;      // valid when has_pose
  std::string color_file;      // e.g. "color/000012.png" (relative to the stage folder)
  std::string depth_file;      // e.g. "depth/000012.exr"
  std::string content_digest;  // SHA-256 over colour and depth file digests ("" when failed)
  uint32_t valid_depth_pixels = 0;
  float median_depth_m = 0;
  bool ok() const { return status == FrameStatus::kOk; }
};

struct FrameIndex {
  std::string session;
  Intrinsics intrinsics;  // of the extracted images (distortion all zero after undistortion)
  SensorTiming timing;    // rolling-shutter readout times (v2; v1 files: global shutter)
  PointNoiseModel noise;  // keypoint point noise (v2; v1 files: the default)
  std::vector<FrameEntry> frames;
  std::vector<const FrameEntry*> OkFrames() const;
};

// v2 added depth_timestamp_ns; v1 files still read (depth time = colour time).
constexpr uint32_t kFrameIndexVersion = 2;
constexpr const char* kFrameIndexName = "frames.idx";

// Atomic write; returns the file's SHA-256.
std::string WriteFrameIndex(const std::string& path, const FrameIndex& index);
// Throws InputError(path, reason) on a missing, truncated, corrupt or newer-version file.
FrameIndex ReadFrameIndex(const std::string& path);
// Loads one extracted frame (colour PNG + depth EXR) from stage_dir; throws InputError.
Frame LoadExtractedFrame(const std::string& stage_dir, const FrameIndex& index, const FrameEntry& entry);
// Only its depth (CV_32FC1 metres, 0 = invalid), without decoding the colour PNG; throws InputError.
// Both read the depth through the process's decoded-depth cache (io/depth_cache.h): the depth
// image may share its pixels with the cache, so treat it as read-only (clone() to modify).
cv::Mat LoadExtractedDepth(const std::string& stage_dir, const FrameEntry& entry);

}  // namespace recon
