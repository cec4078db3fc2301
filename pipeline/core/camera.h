// Pinhole camera intrinsics with the Brown-Conrady (OpenCV / TUM) distortion model.
//
// Image coordinates: pixel (u, v), u right, v down, origin at the centre of the top-left pixel.
// Camera frame: x right, y down, z forward (optical axis); metres.
// distortion = (k1, k2, p1, p2, k3) in OpenCV order; all zero means an ideal pinhole.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>

namespace recon {

struct Intrinsics {
  int width = 640;                                  // image width, px
  int height = 480;                                 // image height, px
  double fx = 525.0, fy = 525.0;                    // focal lengths, px
  double cx = 319.5, cy = 239.5;                    // principal point, px
  std::array<double, 5> distortion{0, 0, 0, 0, 0};  // k1, k2, p1, p2, k3

  bool HasDistortion() const {
    for (double d : distortion)
      if (d != 0.0) return true;
    return false;
  }
  // Pixel of a camera-frame point (no distortion applied). z must be > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& p) const { return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy}; }
  // Camera-frame point at depth z (metres along the optical axis) through pixel (u, v).
  Eigen::Vector3d Backproject(double u, double v, double z) const { return {(u - cx) / fx * z, (v - cy) / fy * z, z}; }
  bool InImage(double u, double v) const { return u >= -0.5 && v >= -0.5 && u < width - 0.5 && v < height - 0.5; }
  bool operator==(const Intrinsics& o) const {
    return width == o.width && height == o.height && fx == o.fx && fy == o.fy && cx == o.cx && cy == o.cy &&
           distortion == o.distortion;
  }
};

}  // namespace recon
