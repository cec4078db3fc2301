// Range images and bearing-angle images of a laser scan (laser_scan.h).
//
// Layouts (LaserImageOptions::layout):
//  - "organised": the scan's own grid: a cloud with height > 1 as it is, or scanner order cut into
//    rows of line_length points (uos: one 2-D scan line per row, point j of the line in column j;
//    3DTK: 226 rows x 360 columns, row 0 the lowest tilt, column 0 the scanner's right).
//  - "rings": multi-beam spinning sensors, z up (x forward, y left: Velodyne/KITTI/Hesai): one row per
//    beam, taken from the `ring` field or, without one, from scanner order (a new beam line starts
//    where the azimuth atan2(y, x) crosses from < 0 to >= 0, as KITTI stores its sweeps); rows sorted
//    by the beam's mean elevation, highest first. Columns: azimuth bins, column 0 at azimuth +180 deg,
//    azimuth decreasing to the right (the view from the sensor, +x in the middle).
//  - "spherical": unorganised clouds, z up: rows of elevation (elevation_max_deg at the top), columns
//    of azimuth as for rings.
// Where several points fall in one pixel the nearest is kept (deterministic).
//
// Bearing angle (Zhuang et al. 2012, eqs. 2-3, after Scaramuzza et al.): for a pixel p and its
// neighbour q, the angle between the beam through p and the segment from q to p:
//   BA = arccos((|p| - |q| cos dphi) / |p - q|),  dphi = arcsin(|p x q| / (|p| |q|)),
// computed as arccos((|p|^2 - p.q) / (|p| |p - q|)) (the same for dphi < 90 deg). A surface facing
// the sensor gives ~90 deg, a grazing one ~0 or ~180 deg. Neighbours of pixel (r, c): diagonal
// (the paper's 45-degree one) q = (r+1, c+1); horizontal q = (r, c+1); vertical q = (r+1, c);
// anti-diagonal q = (r-1, c+1). The angle is stored at p's pixel in radians (float) and as
// round(BA * 255 / pi) (8-bit); 0 where p or q is invalid or out of the image.
// pcl::BearingAngleImage (PCL 1.13) uses the same triangle formula in degrees with the anti-diagonal
// neighbour: its pixel (r, c) holds the angle at p = (r, c) towards q = (r-1, c+1), i.e. our
// kAntiDiagonal at the same pixel; its grey value is trunc(BA_deg * 255 / 180) (ours rounds), and
// it has no validity: invalid (0, 0, 0) neighbours give an angle against the origin.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "pipeline/config/job.h"
#include "pipeline/sources/laser_scan.h"

namespace recon {

// LaserImageOptions (the session's `laser:` block) is declared in pipeline/config/job.h.

struct RangeImage {
  std::string layout;
  cv::Mat range_m;     // CV_32FC1, metres from the sensor origin, 0 = invalid
  cv::Mat valid;       // CV_8UC1, 255 = a return within the range limits, 0 = none
  cv::Mat points;      // CV_32FC3, sensor-frame point (m); (0, 0, 0) where invalid
  cv::Mat directions;  // CV_32FC3, unit beam direction; where invalid: the layout's beam when it knows
                       // one (bin centre, no-return reading), else (0, 0, 0)
  int rows() const { return range_m.rows; }
  int cols() const { return range_m.cols; }
};

// Throws InputError (naming `path`) when the scan does not fit the layout (organised: no line
// length, or a point count that is not a multiple of it).
RangeImage BuildRangeImage(const LaserScan& scan, const LaserImageOptions& o, const std::string& path = "");

enum class BearingNeighbour { kDiagonal, kHorizontal, kVertical, kAntiDiagonal };
// points: CV_32FC3, valid: CV_8UC1 (non-zero = valid). Returns CV_32FC1 radians (see above).
cv::Mat BearingAngleImage(const cv::Mat& points, const cv::Mat& valid,
                          BearingNeighbour neighbour = BearingNeighbour::kDiagonal);
// CV_8UC1: round(BA * 255 / pi).
cv::Mat BearingAngleToU8(const cv::Mat& ba_rad);

}  // namespace recon
