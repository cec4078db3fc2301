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
#include "pipeline/features/detector.h"

namespace recon {

struct CacheFeaturesOptions {
  DetectorOptions detector;     // detector type and its options
  int depth_window_px = 2;      // px, radius of the window searched for a valid depth at a keypoint
  void Check() const;
};

template <class V> void Visit(V& v, SurfOptions& o) {
  v("pyramid", o.pyramid, "", "scale space on a Gaussian image pyramid (false = the paper's growing box filters)");
  v("pre_blur_sigma", o.pre_blur_sigma, "px", "Gaussian blur of the detection image (pyramid only); 0 = none", Min(0));
  v("hessian_threshold", o.hessian_threshold, "", "minimum det(H) response (0..255 intensities, area-normalised)", Min(0));
  v("octaves", o.octaves, "", "number of octaves", Min(1));
  v("intervals", o.intervals, "", "filter sizes per octave", Min(3));
  v("initial_step", o.initial_step, "px", "sampling step of octave 0 (doubles every octave)", Min(1));
  v("max_interp_offset", o.max_interp_offset, "steps", "reject maxima the quadratic fit moves farther", Positive());
  v("scale_dependent_weight", o.scale_dependent_weight, "", "Dxy weight 0.9 scaled by the filters' moment ratio");
  v("edge_ratio", o.edge_ratio, "", "reject edge-like maxima with trace^2/det > (r+1)^2/r; 0 = off", Min(0));
  v("mirror_border", o.mirror_border, "", "box filters see the image mirrored beyond its border (maxima up to border_margin)");
  v("border_margin", o.border_margin, "px", "min distance of a maximum from the image border (level px)", Range(0, 64));
  v("upright", o.upright, "", "U-SURF: no orientation, upright descriptor");
  v("gradients_from_levels", o.gradients_from_levels, "",
    "orientation and descriptor from the gradient of the keypoint's pyramid level (false = Haar wavelets on the image)");
  v("extended", o.extended, "", "128-value descriptor instead of 64");
  v("msurf", o.msurf, "", "M-SURF descriptor window (24 s, overlapping sub-regions) instead of the paper's 20 s");
}
template <class V> void Visit(V& v, OrbOptions& o) {
  v("scale_factor", o.scale_factor, "", "pyramid decimation ratio", Range(1.0001, 4));
  v("levels", o.levels, "", "pyramid levels", Min(1));
  v("edge_threshold", o.edge_threshold, "px", "border without features", Min(0));
  v("fast_threshold", o.fast_threshold, "", "FAST intensity threshold (0..255)", Range(0, 255));
  v("patch_size", o.patch_size, "px", "BRIEF patch side", Min(2));
}
template <class V> void Visit(V& v, SiftOptions& o) {
  v("octave_layers", o.octave_layers, "", "layers per octave", Min(1));
  v("contrast_threshold", o.contrast_threshold, "", "DoG contrast threshold", Min(0));
  v("edge_threshold", o.edge_threshold, "", "principal curvature ratio limit", Positive());
  v("sigma", o.sigma, "px", "Gaussian sigma of octave 0", Positive());
}
template <class V> void Visit(V& v, AkazeOptions& o) {
  v("threshold", o.threshold, "", "detector response threshold (image in [0, 1])", Positive());
  v("octaves", o.octaves, "", "maximum octave evolution", Min(1));
  v("octave_layers", o.octave_layers, "", "sublevels per octave", Min(1));
}
template <class V> void Visit(V& v, DetectorOptions& o) {
  v("type", o.type, "", "detector: surf (ours), orb, sift, akaze", OneOf({"surf", "orb", "sift", "akaze"}));
  v("max_keypoints", o.max_keypoints, "keypoints", "keep the strongest N per frame (0 = all)", Min(0));
  v("grid_cols", o.grid_cols, "cells", "bucketing grid columns (0 or 1 with grid_rows 0 or 1 = off)", Min(0));
  v("grid_rows", o.grid_rows, "cells", "bucketing grid rows", Min(0));
  v("grid_fill", o.grid_fill, "", "give unused cell quota to the strongest leftovers");
  v.Section("surf", o.surf, "our SURF (Bay et al. 2006/2008)");
  v.Section("orb", o.orb, "OpenCV ORB");
  v.Section("sift", o.sift, "OpenCV SIFT");
  v.Section("akaze", o.akaze, "OpenCV AKAZE");
}
template <class V> void Visit(V& v, CacheFeaturesOptions& o) {
  v.Section("detector", o.detector, "2-D feature detector and descriptor");
  v("depth_window_px", o.depth_window_px, "px", "radius of the window searched for a valid depth at a keypoint",
    Range(0, 10));
}

CacheFeaturesOptions CacheFeaturesOptionsFromJob(const JobSpec& job);
const StageDef& CacheFeaturesStage();

}  // namespace recon
