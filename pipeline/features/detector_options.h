// Field tables of DetectorOptions and the OpenCV detectors' options (detector.h; config/options.h
// Visit convention).
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/features/detector.h"
#include "pipeline/features/surf_options.h"

namespace recon {

// The YAML names are ToString's.
inline Choices<DetectorType> DetectorTypeChoices() {
  Choices<DetectorType> c({});
  for (DetectorType t : {DetectorType::kSurf, DetectorType::kOrb, DetectorType::kSift, DetectorType::kAkaze})
    c.items.push_back({ToString(t), t});
  return c;
}
// The type named `name` (as in YAML); false when there is none (for programs taking a type name).
inline bool DetectorTypeNamed(const std::string& name, DetectorType* type) {
  for (const auto& [n, t] : DetectorTypeChoices().items)
    if (n == name) return *type = t, true;
  return false;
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
  v("type", o.type, "", "detector: surf (ours), orb, sift, akaze", DetectorTypeChoices());
  v("max_keypoints", o.max_keypoints, "keypoints", "keep the strongest N per frame (0 = all)", Min(0));
  v("grid_cols", o.grid_cols, "cells", "bucketing grid columns (0 or 1 with grid_rows 0 or 1 = off)", Min(0));
  v("grid_rows", o.grid_rows, "cells", "bucketing grid rows", Min(0));
  v("grid_fill", o.grid_fill, "", "give unused cell quota to the strongest leftovers");
  v.Section("surf", o.surf, "our SURF (Bay et al. 2006/2008)");
  v.Section("orb", o.orb, "OpenCV ORB");
  v.Section("sift", o.sift, "OpenCV SIFT");
  v.Section("akaze", o.akaze, "OpenCV AKAZE");
}

}  // namespace recon
