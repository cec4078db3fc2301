// 20_features/<frame>.feat: one frame's cached features (binary artifact "RCFEAT01", v1).
//
// Payload: cache key (string: SHA-256 of the frame's content digest + detector options +
// producer version), frame id (uint32), detector name (string), descriptor kind (uint8), descriptor
// columns (uint32); then per keypoint: x, y, size, angle_deg, response (float32), octave (int16),
// laplacian_sign (int8), depth_m (float32), point_cam x y z (float32, camera frame, metres);
// then all descriptors as one contiguous row-major block (N x cols of float32 or uint8).
#pragma once

#include <string>

#include "pipeline/core/types.h"
#include "pipeline/features/feature_set.h"

namespace recon {

struct FeatureFile {
  std::string cache_key;
  frame_id_t frame_id = 0;
  FeatureSet features;  // with depth_m / points_cam filled
};

constexpr uint32_t kFeatureFileVersion = 1;
// "000012.feat": the file of frame `id` in 20_features/.
std::string FeatureFileName(frame_id_t id);

// Atomic write; returns the file's SHA-256. features must have depth attached.
std::string WriteFeatureFile(const std::string& path, const FeatureFile& file);
// Throws InputError(path, reason) on a missing, truncated, corrupt or newer-version file.
// with_descriptors false: keypoints, depths and points only, descriptors left a 0 x D matrix (an
// exception to FeatureSet's descriptors.rows == keypoints.size(), for stages that never match:
// align_pairs). The whole file is validated either way.
FeatureFile ReadFeatureFile(const std::string& path, bool with_descriptors = true);
// Only the cache key (reads and validates the whole file; cheap next to detection).
std::string ReadFeatureCacheKey(const std::string& path);

}  // namespace recon
