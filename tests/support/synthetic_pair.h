// Synthetic frame pair with exact ground truth for the correspondence tests, the runtime benchmark
// and the far/middle/near accuracy experiments: an analytic indoor scene (floor, tilted back
// wall, side walls, two boxes, two spheres; 0.55 m to beyond 3 m from the source camera)
// ray-cast into depth images from two poses, keypoints sampled in the source image, their true
// projections in the target image, and a chosen fraction of the matches replaced by wrong ones.
//
// Frames: the world is the source camera frame (x right, y down, z forward, metres); the target
// camera sees p_t = target_from_source * p_s. Depth noise: Gaussian, sigma(z) = noise_scale *
// (0.0012 + 0.0019 (z - 0.4)^2) m (Kinect v1, Nguyen et al. 2012), plus holes (depth 0) at a
// fraction of the pixels. Deterministic for a seed; thread safe.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/correspondence/matching.h"

namespace recon {

struct SyntheticPairOptions {
  Intrinsics intrinsics;                              // default 640 x 480, f 525
  int num_matches = 1000;                             // matches generated
  double outlier_fraction = 0.3;                      // fraction replaced by wrong matches, [0, 1]
  double rotation_deg = 1.5;                          // target_from_source rotation angle, deg
  Eigen::Vector3d rotation_axis{0.2, 1.0, 0.1};       // (normalised internally)
  Eigen::Vector3d translation_m{0.04, -0.015, 0.03};  // target_from_source translation, m
  double depth_noise_scale = 1.0;                     // multiplier on the Kinect sigma(z); 0 = exact depth
  double hole_fraction = 0.01;                        // pixels with depth 0
  double pixel_noise_px = 0.3;                        // Gaussian noise on the true target pixels, px
  double min_depth_m = 0.5;                           // source keypoints only where min <= z <= max
  double max_depth_m = 3.0;
  double outlier_min_offset_px = 20.0;  // a wrong match lands at least this far from the true pixel
};

struct SyntheticPair {
  Intrinsics intrinsics;
  Rigid3d target_from_source;                       // ground truth
  cv::Mat depth_s, depth_t;                         // CV_32FC1 metres, noisy, 0 = hole
  std::vector<Eigen::Vector2f> pixels_s, pixels_t;  // keypoint k of each frame, px
  std::vector<Eigen::Vector3d> true_points_s;       // exact 3-D point of source keypoint k, m
  std::vector<Match> matches;                       // match k = (k, k)
  std::vector<bool> inlier;                         // ground truth per match
};

SyntheticPair MakeSyntheticPair(const SyntheticPairOptions& opts, uint64_t seed);

// Noise-free depth (z along the optical axis, metres; 0 where no surface) of the scene seen by a
// camera placed at world_from_cam.
cv::Mat RenderSyntheticDepth(const Intrinsics& intrinsics, const Rigid3d& world_from_cam);

}  // namespace recon
