// Stage cache_features: 10_frames/ -> 20_features/.
//
// Artifacts (in <workspace>/<session>/20_features/):
//   NNNNNN.feat      per extracted frame: keypoints, descriptors (one contiguous block), depth at
//                    each keypoint and its camera-frame 3-D point (pipeline/features/feature_file.h)
//   features.tsv     per frame: id, keypoints, keypoints with depth, seconds, reused or computed
//   manifest.yaml    written last
// Cache: each .feat carries its key = SHA-256(frame content digest, resolved detector options,
// producer version). A rerun recomputes only frames whose key differs or whose file is missing or
// corrupt; the rest are reused. Parallel over frames (OpenMP; OpenCV's own pool set to 1 thread),
// identical output for any thread count.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/stage/stage.h"
#include "pipeline/features/detector_options.h"

namespace recon {

struct CacheFeaturesOptions {
  DetectorOptions detector;     // detector type and its options
  int depth_window_px = 2;      // px, radius of the window searched for a valid depth at a keypoint
  void Check() const;
};

template <class V> void Visit(V& v, CacheFeaturesOptions& o) {
  v.Section("detector", o.detector, "2-D feature detector and descriptor");
  v("depth_window_px", o.depth_window_px, "px", "radius of the window searched for a valid depth at a keypoint",
    Range(0, 10));
}

CacheFeaturesOptions CacheFeaturesOptionsFromJob(const JobSpec& job);
const StageDef& CacheFeaturesStage();

}  // namespace recon
