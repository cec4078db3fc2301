// The geometry of a sensor's image, pinhole camera or laser range image, behind one small
// interface: the unit beam of a pixel, a pixel + range lifted to a 3-D point, a point projected to
// its pixel, the angle between two beams. Pixel coordinates: u right (column), v down (row), pixel
// centres at integers; sensor frame, metres, radians. Not adopted by the stages yet.
//  - PinholeSensor: Intrinsics without distortion; camera frame x right, y down, z forward. Note
//    depth images store z along the optical axis: LiftDepth(u, v, z); Lift takes the range along the beam.
//  - SphericalSensor: the "spherical" and "rings" layouts of sources/range_image.h (frame z up, x
//    forward, y left): column u has azimuth pi - (u + 0.5) * 2 pi / cols (+180 deg at the left edge,
//    decreasing to the right); row v has elevation top - (v + 0.5) * step (spherical) or the
//    row's entry of a table (rings: one elevation per beam, decreasing, interpolated between rows).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "pipeline/core/camera.h"

namespace recon {

class SensorModel {
 public:
  virtual ~SensorModel() = default;
  virtual int width() const = 0;
  virtual int height() const = 0;
  // Unit beam through pixel (u, v), sensor frame.
  virtual Eigen::Vector3d Beam(double u, double v) const = 0;
  // Pixel of a sensor-frame point; false when the point has none (behind a camera, outside the rows).
  virtual bool Project(const Eigen::Vector3d& p, double* u, double* v) const = 0;
  // Point at range_m along the beam of pixel (u, v).
  Eigen::Vector3d Lift(double u, double v, double range_m) const { return range_m * Beam(u, v); }
  // Angle between two beams (any length), rad in [0, pi]; atan2 form, exact for small angles.
  static double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::atan2(a.cross(b).norm(), a.dot(b));
  }
};

class PinholeSensor : public SensorModel {
 public:
  explicit PinholeSensor(const Intrinsics& k) : k_(k) {}
  int width() const override { return k_.width; }
  int height() const override { return k_.height; }
  Eigen::Vector3d Beam(double u, double v) const override { return k_.Backproject(u, v, 1.0).normalized(); }
  bool Project(const Eigen::Vector3d& p, double* u, double* v) const override {
    if (!(p.z() > 0)) return false;
    const Eigen::Vector2d px = k_.Project(p);
    *u = px.x();
    *v = px.y();
    return true;
  }
  Eigen::Vector3d LiftDepth(double u, double v, double z) const { return k_.Backproject(u, v, z); }
  const Intrinsics& intrinsics() const { return k_; }

 private:
  Intrinsics k_;
};

class SphericalSensor : public SensorModel {
 public:
  // Spherical layout: rows x cols, elevation from top_rad (upper edge) down by (top - bottom) / rows.
  SphericalSensor(int rows, int cols, double bottom_rad, double top_rad) : rows_(rows), cols_(cols) {
    const double step = (top_rad - bottom_rad) / rows;
    for (int r = 0; r < rows; ++r) elevation_.push_back(top_rad - (r + 0.5) * step);
  }
  // Rings layout: one elevation per row (rad, strictly decreasing: highest beam first).
  SphericalSensor(std::vector<double> row_elevation_rad, int cols)
      : rows_(static_cast<int>(row_elevation_rad.size())), cols_(cols), elevation_(std::move(row_elevation_rad)) {}
  int width() const override { return cols_; }
  int height() const override { return rows_; }
  Eigen::Vector3d Beam(double u, double v) const override {
    const double az = M_PI - (u + 0.5) * 2 * M_PI / cols_, el = ElevationOfRow(v);
    return Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  }
  bool Project(const Eigen::Vector3d& p, double* u, double* v) const override {
    if (!(p.norm() > 0)) return false;
    const double az = std::atan2(p.y(), p.x()), el = std::atan2(p.z(), std::hypot(p.x(), p.y()));
    double c = (M_PI - az) / (2 * M_PI) * cols_ - 0.5;
    if (c < -0.5) c += cols_;
    if (c >= cols_ - 0.5) c -= cols_;
    *u = c;
    return RowOfElevation(el, v);
  }
  double ElevationOfRow(double v) const {
    if (rows_ == 1) return elevation_[0];
    const int r = std::clamp(static_cast<int>(std::floor(v)), 0, rows_ - 2);
    return elevation_[r] + (v - r) * (elevation_[r + 1] - elevation_[r]);  // linear, extrapolated at the ends
  }

 private:
  bool RowOfElevation(double el, double* v) const {
    if (rows_ == 1) {
      *v = 0;
      return true;
    }
    // Half a row beyond the outer beams still belongs to the image.
    const double half_top = 0.5 * (elevation_[0] - elevation_[1]);
    const double half_bottom = 0.5 * (elevation_[rows_ - 2] - elevation_[rows_ - 1]);
    if (el > elevation_[0] + half_top || el < elevation_[rows_ - 1] - half_bottom) return false;
    int r = 0;
    while (r < rows_ - 2 && el < elevation_[r + 1]) ++r;
    *v = r + (el - elevation_[r]) / (elevation_[r + 1] - elevation_[r]);
    return true;
  }
  int rows_, cols_;
  std::vector<double> elevation_;  // per row, rad, decreasing
};

}  // namespace recon
