// 30_correspondences/<i>_<j>.corr: one frame pair's matches with the filter that rejected each
// (binary artifact "RCCORR01", v1).
//
// Payload: source frame id i, target frame id j (uint32, i < j), PairStatus (uint8), has_transform
// (uint8) and RANSAC's target_from_source = j_from_i (tx ty tz qx qy qz qw, float64); then per
// match: source keypoint index, target keypoint index (int32, rows of the two frames' .feat
// files), descriptor distance (float32), RejectReason (uint8, 0 = kept).
#pragma once

#include <string>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/correspondence/filter_chain.h"

namespace recon {

struct PairCorrespondences {
  FramePair pair;
  PairStatus status = PairStatus::kOk;
  bool has_transform = false;
  Rigid3d j_from_i;  // RANSAC's estimate when has_transform
  std::vector<Match> matches;
  std::vector<RejectReason> reasons;  // one per match
  std::vector<int> Kept() const;      // indices of matches with kKept, ascending
};

constexpr uint32_t kCorrFileVersion = 1;
std::string CorrFileName(const FramePair& p);  // "000012_000013.corr"
// Atomic write; returns the file's SHA-256.
std::string WriteCorrFile(const std::string& path, const PairCorrespondences& c);
// Throws InputError(path, reason) on a missing, truncated, corrupt or newer-version file.
PairCorrespondences ReadCorrFile(const std::string& path);

}  // namespace recon
