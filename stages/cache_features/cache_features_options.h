// Options of stage cache_features with their field table; header-only, so that a stage that reads
// them (refine_bundle, align_pairs) needs neither this stage's library nor its StageDef.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/features/detector_options.h"
#include "pipeline/stage/stage.h"

namespace recon {

// What shapes a frame's features: their resolved YAML keys each frame's cache entry.
struct FeatureDetectionOptions {
  DetectorOptions detector;  // detector type and its options
  int depth_window_px = 2;   // px, radius of the window searched for a valid depth at a keypoint
};

struct CacheFeaturesOptions : FeatureDetectionOptions {
  double max_failed_fraction = 0.1;  // share of unreadable frames above which the stage fails
  void Check() const {
    CheckUnder("stages.cache_features.detector.", [&] { detector.Check(); });
  }
};

template <class V> void Visit(V& v, FeatureDetectionOptions& o) {
  v.Section("detector", o.detector, "2-D feature detector and descriptor");
  v("depth_window_px", o.depth_window_px, "px", "radius of the window searched for a valid depth at a keypoint",
    Range(0, 10));
}
template <class V> void Visit(V& v, CacheFeaturesOptions& o) {
  Visit(v, static_cast<FeatureDetectionOptions&>(o));
  v("max_failed_fraction", o.max_failed_fraction, "", "share of unreadable frames above which the stage fails",
    Range(0, 1));
}

inline CacheFeaturesOptions CacheFeaturesOptionsFromJob(const JobSpec& job) {
  return StageOptionsFromJob<CacheFeaturesOptions>(job, StageId::kCacheFeatures);
}

}  // namespace recon
