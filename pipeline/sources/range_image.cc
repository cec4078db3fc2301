#include "pipeline/sources/range_image.h"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <map>

#include "pipeline/core/error.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

RangeImage EmptyImage(const std::string& layout, int rows, int cols) {
  RangeImage im;
  im.layout = layout;
  im.range_m = cv::Mat::zeros(rows, cols, CV_32FC1);
  im.valid = cv::Mat::zeros(rows, cols, CV_8UC1);
  im.points = cv::Mat::zeros(rows, cols, CV_32FC3);
  im.directions = cv::Mat::zeros(rows, cols, CV_32FC3);
  return im;
}

bool InRange(double r, const LaserImageOptions& o) {
  return r > 0 && r >= o.min_range_m && (o.max_range_m <= 0 || r <= o.max_range_m);
}

// Puts point i at (row, col), keeping the nearer point when the pixel is taken already.
void Splat(const LaserScan& scan, size_t i, int row, int col, const LaserImageOptions& o, RangeImage* im) {
  const Eigen::Vector3f& p = scan.points[i];
  const float r = p.norm();
  if (!(r > 0) || !std::isfinite(r)) return;
  if (!scan.valid[i] || !InRange(r, o)) {
    // A no-return reading still gives the beam when no return lands in the pixel.
    cv::Vec3f& d = im->directions.at<cv::Vec3f>(row, col);
    if (!im->valid.at<uint8_t>(row, col)) d = cv::Vec3f(p.x() / r, p.y() / r, p.z() / r);
    return;
  }
  float& best = im->range_m.at<float>(row, col);
  if (best > 0 && best <= r) return;
  best = r;
  im->valid.at<uint8_t>(row, col) = 255;
  im->points.at<cv::Vec3f>(row, col) = cv::Vec3f(p.x(), p.y(), p.z());
  im->directions.at<cv::Vec3f>(row, col) = cv::Vec3f(p.x() / r, p.y() / r, p.z() / r);
}

int AzimuthBins(const LaserImageOptions& o) {
  return o.azimuth_bins > 0 ? o.azimuth_bins : std::max(1, static_cast<int>(std::lround(360.0 / o.resolution_deg)));
}

// Column of azimuth az (rad, atan2(y, x)): +180 deg at column 0, decreasing to the right.
int AzimuthColumn(double az, int bins) {
  int c = static_cast<int>(std::floor((M_PI - az) / (2 * M_PI) * bins));
  return ((c % bins) + bins) % bins;
}
double ColumnAzimuth(int c, int bins) { return M_PI - (c + 0.5) * 2 * M_PI / bins; }

Eigen::Vector3f Beam(double az, double el) {
  return Eigen::Vector3f(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

// Bin-centre beams for the pixels that got neither a return nor a no-return reading.
void FillBeams(RangeImage* im, const std::vector<double>& row_elevation) {
  const int bins = im->cols();
  for (int r = 0; r < im->rows(); ++r) {
    if (std::isnan(row_elevation[r])) continue;
    for (int c = 0; c < bins; ++c) {
      cv::Vec3f& d = im->directions.at<cv::Vec3f>(r, c);
      if (d[0] != 0 || d[1] != 0 || d[2] != 0) continue;
      const Eigen::Vector3f b = Beam(ColumnAzimuth(c, bins), row_elevation[r]);
      d = cv::Vec3f(b.x(), b.y(), b.z());
    }
  }
}

RangeImage Organised(const LaserScan& scan, const LaserImageOptions& o, const std::string& path) {
  int cols = scan.height > 1 ? scan.width : (o.line_length > 0 ? o.line_length : scan.line_length);
  if (cols <= 0)
    throw InputError(path,
                     "organised layout: the scan is not organised and has no line length (set laser.line_length)");
  if (scan.size() % static_cast<size_t>(cols) != 0)
    throw InputError(
        path, fmt::format("organised layout: {} points are not a multiple of the line length {}", scan.size(), cols));
  const int rows = static_cast<int>(scan.size() / cols);
  RangeImage im = EmptyImage("organised", rows, cols);
  for (size_t i = 0; i < scan.size(); ++i)
    Splat(scan, i, static_cast<int>(i / cols), static_cast<int>(i % cols), o, &im);
  return im;
}

RangeImage Rings(const LaserScan& scan, const LaserImageOptions& o) {
  // Beam of every point: the ring field, or the scanner-order line (azimuth wrap from < 0 to >= 0).
  std::vector<int> beam(scan.size(), 0);
  if (!scan.ring.empty()) {
    beam = scan.ring;
  } else {
    int line = 0;
    double prev = 0;
    bool have_prev = false;
    for (size_t i = 0; i < scan.size(); ++i) {
      const Eigen::Vector3f& p = scan.points[i];
      if (!scan.valid[i]) {
        beam[i] = line;
        continue;
      }
      const double az = std::atan2(p.y(), p.x());
      if (have_prev && prev < 0 && az >= 0) ++line;
      prev = az;
      have_prev = true;
      beam[i] = line;
    }
  }
  // Rows by mean elevation of each beam, highest first.
  std::map<int, std::pair<double, int>> sum;  // beam -> (sum of elevations, count)
  for (size_t i = 0; i < scan.size(); ++i) {
    if (!scan.valid[i]) continue;
    const Eigen::Vector3f& p = scan.points[i];
    auto& s = sum[beam[i]];
    s.first += std::atan2(p.z(), std::hypot(p.x(), p.y()));
    ++s.second;
  }
  std::vector<std::pair<double, int>> order;  // (mean elevation, beam)
  for (const auto& [b, s] : sum) order.push_back({s.first / s.second, b});
  std::sort(order.begin(), order.end(),
            [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
  const int rows = o.ring_count > 0 ? o.ring_count : static_cast<int>(order.size());
  std::map<int, int> row_of;
  std::vector<double> row_elevation(rows, std::nan(""));
  for (int r = 0; r < static_cast<int>(order.size()) && r < rows; ++r) {
    row_of[order[r].second] = r;
    row_elevation[r] = order[r].first;
  }
  const int bins = AzimuthBins(o);
  RangeImage im = EmptyImage("rings", std::max(rows, 1), bins);
  for (size_t i = 0; i < scan.size(); ++i) {
    const auto it = row_of.find(beam[i]);
    if (it == row_of.end()) continue;
    const Eigen::Vector3f& p = scan.points[i];
    Splat(scan, i, it->second, AzimuthColumn(std::atan2(p.y(), p.x()), bins), o, &im);
  }
  FillBeams(&im, row_elevation);
  return im;
}

RangeImage Spherical(const LaserScan& scan, const LaserImageOptions& o) {
  const double span = o.elevation_max_deg - o.elevation_min_deg;
  const int rows =
      o.elevation_bins > 0 ? o.elevation_bins : std::max(1, static_cast<int>(std::lround(span / o.resolution_deg)));
  const int bins = AzimuthBins(o);
  const double step = span * kDeg / rows, top = o.elevation_max_deg * kDeg;
  RangeImage im = EmptyImage("spherical", rows, bins);
  for (size_t i = 0; i < scan.size(); ++i) {
    const Eigen::Vector3f& p = scan.points[i];
    const double el = std::atan2(p.z(), std::hypot(p.x(), p.y()));
    const int r = static_cast<int>(std::floor((top - el) / step));
    if (r < 0 || r >= rows) continue;
    Splat(scan, i, r, AzimuthColumn(std::atan2(p.y(), p.x()), bins), o, &im);
  }
  std::vector<double> row_elevation(rows);
  for (int r = 0; r < rows; ++r) row_elevation[r] = top - (r + 0.5) * step;
  FillBeams(&im, row_elevation);
  return im;
}

}  // namespace

RangeImage BuildRangeImage(const LaserScan& scan, const LaserImageOptions& o, const std::string& path) {
  if (scan.valid.size() != scan.points.size()) throw InputError(path, "scan without a validity per point");
  if (o.layout == "rings") return Rings(scan, o);
  if (o.layout == "spherical") return Spherical(scan, o);
  return Organised(scan, o, path);
}

cv::Mat BearingAngleImage(const cv::Mat& points, const cv::Mat& valid, BearingNeighbour neighbour) {
  CV_Assert(points.type() == CV_32FC3 && valid.type() == CV_8UC1 && points.size() == valid.size());
  int dr = 1, dc = 1;
  if (neighbour == BearingNeighbour::kHorizontal) dr = 0;
  if (neighbour == BearingNeighbour::kVertical) dc = 0;
  if (neighbour == BearingNeighbour::kAntiDiagonal) dr = -1;
  const int rows = points.rows, cols = points.cols;
  cv::Mat ba = cv::Mat::zeros(rows, cols, CV_32FC1);
  for (int r = std::max(0, -dr); r < rows - std::max(0, dr); ++r) {
    const cv::Vec3f* P = points.ptr<cv::Vec3f>(r);
    const cv::Vec3f* Q = points.ptr<cv::Vec3f>(r + dr);
    const uint8_t* vp = valid.ptr<uint8_t>(r);
    const uint8_t* vq = valid.ptr<uint8_t>(r + dr);
    float* out = ba.ptr<float>(r);
    for (int c = 0; c + dc < cols; ++c) {
      if (!vp[c] || !vq[c + dc]) continue;
      const cv::Vec3f& p = P[c];
      const cv::Vec3f& q = Q[c + dc];
      const float pp = p.dot(p), pq = p.dot(q);
      const cv::Vec3f d = p - q;
      const float dd = d.dot(d);
      if (!(pp > 0) || !(dd > 0)) continue;
      const float cosba = std::clamp((pp - pq) / std::sqrt(pp * dd), -1.f, 1.f);
      out[c] = std::acos(cosba);
    }
  }
  return ba;
}

cv::Mat BearingAngleToU8(const cv::Mat& ba_rad) {
  cv::Mat u8;
  ba_rad.convertTo(u8, CV_8U, 255.0 / M_PI);  // saturating, rounds to nearest
  return u8;
}

}  // namespace recon
