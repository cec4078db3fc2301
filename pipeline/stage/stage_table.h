// The pipeline's stages in run order: the one table of their identity. The runner, `recon stages`,
// the stage executables and CMake (stages/CMakeLists.txt reads the X(...) rows of this file) all
// derive from it; a stage's folder name is written nowhere else.
//
// Columns: enum id, name (job key under `stages:`, source folder stages/<name>/), workspace folder
// under <workspace>/<session>/, executable in build/bin/.
#pragma once

#include <optional>
#include <string>
#include <vector>

// clang-format off
#define RECON_STAGE_TABLE(X)                                                                          \
  X(kCalibrateExtrinsics,   calibrate_extrinsics,   "05_calibration",     "recon-calibrate-extrinsics")   \
  X(kExtractFrames,         extract_frames,         "10_frames",          "recon-extract-frames")         \
  X(kCacheFeatures,         cache_features,         "20_features",        "recon-cache-features")         \
  X(kFilterCorrespondences, filter_correspondences, "30_correspondences", "recon-filter-correspondences") \
  X(kAlignPairs,            align_pairs,            "40_pairwise",        "recon-align-pairs")            \
  X(kRefineBundle,          refine_bundle,          "50_refined",         "recon-refine-bundle")          \
  X(kFuseMap,               fuse_map,               "60_map",             "recon-fuse-map")
// clang-format on

namespace recon {

enum class StageId {
#define RECON_STAGE_ENUM(id, name, folder, binary) id,
  RECON_STAGE_TABLE(RECON_STAGE_ENUM)
#undef RECON_STAGE_ENUM
};

struct StageIdentity {
  StageId id;
  std::string name;    // "extract_frames"
  std::string folder;  // "10_frames"
  std::string binary;  // "recon-extract-frames"
};

// Every stage in run order (index = position in the pipeline).
const std::vector<StageIdentity>& StageTable();
const StageIdentity& Identity(StageId id);
size_t StageIndex(StageId id);
// The stage of that name, or nullopt.
std::optional<StageId> FindStageId(const std::string& name);
std::vector<std::string> StageNames();

}  // namespace recon
