// Stage cache_features: 10_frames/ -> 20_features/.
//
// Artifacts (in <workspace>/<session>/20_features/):
//   NNNNNN.feat      per extracted frame: keypoints, descriptors (one contiguous block), depth at
//                    each keypoint and its camera-frame 3-D point (pipeline/features/feature_file.h)
//   features.tsv     per frame: id, keypoints, keypoints with depth
//   features_timing.tsv  per frame: id, seconds, cache or computed (not a manifest output: it changes
//                    on every rerun, so it is not part of the digest later stages depend on)
//   manifest.yaml    written last
// Cache: each .feat carries its key = SHA-256(frame content digest, resolved detector options,
// producer version). A rerun recomputes only frames whose key differs or whose file is missing or
// corrupt; the rest are reused. Parallel over frames (OpenMP; OpenCV's own pool set to 1 thread),
// identical output for any thread count.
#pragma once

#include "pipeline/stage/stage.h"
#include "stages/cache_features/cache_features_options.h"

namespace recon {

const StageDef& CacheFeaturesStage();

}  // namespace recon
