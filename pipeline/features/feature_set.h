// The in-memory result of every feature detector (SURF, ORB, SIFT, AKAZE): keypoints, their
// descriptors and, once AttachDepth has run, the depth and camera-frame 3-D point of each keypoint.
//
// This struct is what the cache_features stage serialises (.feat files); keep it simple and stable.
//
// Coordinates: pixel (x = u right, y = v down), origin at the centre of the top-left pixel, as in
// pipeline/core/camera.h. Camera frame: x right, y down, z forward, metres.
//
// Invariants of a FeatureSet returned by DetectFeatures / DetectSurf:
//  - descriptors.rows == keypoints.size(); descriptors is continuous (isContinuous()), one row per
//    keypoint in the same order; CV_32F for kFloat32 (SURF 64 or 128, SIFT 128), CV_8U for kBinary
//    (ORB 32 bytes, AKAZE/MLDB 61 bytes). With zero keypoints descriptors is a 0 x D matrix of the
//    right type (D of the detector), never an uninitialised Mat. (ReadFeatureFile without
//    descriptors also leaves it 0 x D.)
//  - keypoints are sorted by decreasing response (ties broken by y, then x), so truncating the
//    vector keeps the strongest.
//  - depth_m and points_cam are empty until AttachDepth fills them (then both have one entry per
//    keypoint).
// Thread safety: plain data; AttachDepth is a pure function of its arguments.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"

namespace recon {

struct Keypoint {
  float x = 0.f, y = 0.f;  // position, px (u right, v down), sub-pixel
  // Diameter of the meaningful neighbourhood, px, OpenCV KeyPoint convention (SIFT: 2 sigma).
  // SURF: size = 2 s, where s = 1.2 * L / 9 is the SURF scale of a box filter of side L px
  // (s is the sigma of the Gaussian second derivative the box approximates); so s = size / 2,
  // the orientation radius is 6 s = 3 size and the descriptor window is 20 s = 10 size.
  float size = 0.f;
  float angle_deg = -1.f;     // orientation in [0, 360), degrees, clockwise on screen (atan2 in the
                              // y-down image frame, OpenCV convention); -1 when none (U-SURF)
  float response = 0.f;       // detector strength; SURF: interpolated det(H) of the box filters
                              // on 0..255 intensities, normalised by filter area
  int16_t octave = 0;         // SURF: octave index 0..; SIFT: signed octave (-1 = upsampled);
                              // ORB/AKAZE: pyramid level / evolution octave
  int8_t laplacian_sign = 0;  // SURF: sign of the Hessian trace, +1 (dark blob on bright
                              // background) or -1 (bright blob); 0 for other detectors
};

enum class DescriptorKind : uint8_t { kFloat32 = 0, kBinary = 1 };
const char* ToString(DescriptorKind kind);

struct FeatureSet {
  std::vector<Keypoint> keypoints;
  cv::Mat descriptors;  // N x D, CV_32F (kFloat32) or CV_8U (kBinary)
  DescriptorKind kind = DescriptorKind::kFloat32;
  std::string detector;  // "surf", "orb", "sift", "akaze" (informative)
  // Filled by AttachDepth, one entry per keypoint; 0 / (0,0,0) where no valid depth was found.
  std::vector<float> depth_m;               // metres along the optical axis
  std::vector<Eigen::Vector3f> points_cam;  // camera-frame point, metres

  size_t size() const { return keypoints.size(); }
  bool empty() const { return keypoints.empty(); }
  bool has_depth() const { return depth_m.size() == keypoints.size() && points_cam.size() == keypoints.size(); }
  // True when keypoint i has a valid depth (after AttachDepth).
  bool HasDepth(size_t i) const { return i < depth_m.size() && depth_m[i] > 0.f; }
};

// The window search of AttachDepth at one sub-pixel position (x, y) of a CV_32FC1 metres image:
// the depth of the nearest valid pixel as below, 0 when there is none. Thread safe once built;
// throws ConfigError when window_radius_px < 0.
class DepthWindowLookup {
 public:
  explicit DepthWindowLookup(int window_radius_px);
  float operator()(const cv::Mat& depth_m, double x, double y) const;
  // The pixel that operator() takes its depth from; false when there is none.
  bool Find(const cv::Mat& depth_m, double x, double y, int* u_out, int* v_out) const;

 private:
  struct Offset {
    int dx, dy, d2;
  };
  std::vector<Offset> offsets_;
};

// Depth lookup for every keypoint. For keypoint (x, y) the pixel (round(x), round(y)) and its
// neighbours within a (2 r + 1) x (2 r + 1) window (r = window_radius_px, Chebyshev) are searched,
// nearest first (Euclidean pixel distance, ties in a fixed order: smaller dy, then smaller dx); the
// first finite depth > 0 is used. The 3-D point is the back-projection of the keypoint's sub-pixel
// position (x, y) at that depth through the ideal pinhole of `intrinsics` (distortion ignored:
// give undistorted images, as Frame holds). When no valid depth lies in the window, depth 0 and
// the zero point are stored (HasDepth(i) false).
// depth_m: CV_32FC1, metres, 0 (or NaN / negative) = invalid; any size (pixels outside it count as
// invalid). Throws InputError when depth_m is non-empty and not CV_32FC1, ConfigError when
// window_radius_px < 0. Replaces any earlier depth_m / points_cam.
void AttachDepth(const cv::Mat& depth_m, const Intrinsics& intrinsics, int window_radius_px, FeatureSet* features);

// AttachDepth for a laser frame (not a pinhole image): the same window search on the range image
// (range_m, CV_32FC1, metres from the sensor origin, 0 = no return) picks the pixel, and the
// keypoint gets that pixel's own sensor-frame point (points, CV_32FC3 of the same size, metres,
// from extract_frames' laser/NNNNNN.points.f32); depth_m holds the range there. Throws InputError
// on mismatched types or sizes, ConfigError when window_radius_px < 0.
void AttachLaserPoints(const cv::Mat& range_m, const cv::Mat& points, int window_radius_px, FeatureSet* features);

}  // namespace recon
