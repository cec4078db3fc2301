// One entry point for every 2-D feature detector the pipeline offers: our SURF (surf.h, default)
// and OpenCV 4.6's ORB, SIFT and AKAZE (features2d).
//
// All return a FeatureSet (feature_set.h) with keypoints sorted by decreasing response and capped
// at max_keypoints by the same rule (SelectKeypoints in surf.h; bucketing applies to every type).
// Descriptor kinds: surf -> kFloat32 64 (128 extended); sift -> kFloat32 128;
// orb -> kBinary 32 bytes; akaze -> kBinary 61 bytes (MLDB, full size, 3 channels).
// Keypoint fields for the OpenCV types: size/angle/response as OpenCV gives them (angle -1 stays
// -1), octave = OpenCV's octave (SIFT: unpacked signed octave, the low byte), laplacian_sign 0.
//
// Determinism: SURF is bit-identical for any thread count. The OpenCV detectors run with
// OpenCV's own thread pool (cv::setNumThreads); they are deterministic run to run on one machine.
// Thread safety: DetectFeatures may be called concurrently (each call creates its own OpenCV
// detector object).
// Failure: empty, flat or black images give zero keypoints (a 0 x D descriptor matrix of the right
// type); images that are not 8-bit grey / BGR / BGRA throw InputError; bad options ConfigError.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "pipeline/features/feature_set.h"
#include "pipeline/features/surf.h"

namespace recon {

struct OrbOptions {
  float scale_factor = 1.2f;  // pyramid decimation ratio, > 1
  int levels = 8;             // pyramid levels, >= 1
  int edge_threshold = 31;    // border without features, px (>= patch_size / 2 recommended)
  int fast_threshold = 20;    // FAST intensity threshold, 0..255
  int patch_size = 31;        // BRIEF patch side, px, >= 2
};

struct SiftOptions {
  int octave_layers = 3;             // layers per octave (Lowe: 3)
  double contrast_threshold = 0.04;  // DoG contrast threshold (OpenCV scale: divided by layers)
  double edge_threshold = 10.0;      // principal curvature ratio limit
  double sigma = 1.6;                // Gaussian sigma of octave 0 input
};

struct AkazeOptions {
  float threshold = 0.001f;  // detector response threshold (image scaled to [0, 1])
  int octaves = 4;           // maximum octave evolution
  int octave_layers = 4;     // sublevels per octave
};

enum class DetectorType : uint8_t { kSurf = 0, kOrb = 1, kSift = 2, kAkaze = 3 };
const char* ToString(DetectorType t);  // "surf", "orb", "sift", "akaze": YAML and FeatureSet::detector

struct DetectorOptions {
  DetectorType type = DetectorType::kSurf;
  int max_keypoints = 1500;  // cap by response for every type (0 = no cap); overrides surf.max_keypoints
  int grid_cols = 0;         // bucketing grid for every type (see SurfOptions); overrides surf.grid_*
  int grid_rows = 0;
  bool grid_fill = true;  // fill unused cell quota with the strongest leftovers
  SurfOptions surf;       // type "surf" (its max_keypoints / grid_* are replaced by the above)
  OrbOptions orb;
  SiftOptions sift;
  AkazeOptions akaze;

  // Throws ConfigError naming the key ("max_keypoints", "surf.<key>", "orb.<key>", ...).
  void Check() const;
};

FeatureSet DetectFeatures(const cv::Mat& image_bgr_or_gray, const DetectorOptions& opts = {});

}  // namespace recon
