#include "pipeline/eval/plots.h"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

const cv::Scalar kBlack(0, 0, 0), kGrid(225, 225, 225), kBlue(200, 90, 20), kRed(40, 40, 210), kWhite(255, 255, 255);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr int kLeft = 80, kRight = 20, kTop = 40, kBottom = 55;

double NiceStep(double range, int target_ticks) {
  if (!(range > 0)) return 1.0;
  const double raw = range / target_ticks;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

std::string TickLabel(double v, double step) {
  const int decimals = std::max(0, int(-std::floor(std::log10(step) + 1e-9)));
  return fmt::format("{:.{}f}", std::abs(v) < 0.5 * step * 1e-6 ? 0.0 : v, decimals);
}

// Linear map data -> pixels for one plot area.
struct Frame2d {
  double x0, y0;  // data value at the plot's left / bottom edge
  double sx, sy;  // px per unit
  int left, top, right, bottom;
  cv::Point Px(double x, double y) const {
    return {int(std::lround(left + (x - x0) * sx)), int(std::lround(bottom - (y - y0) * sy))};
  }
};

void DrawAxes(cv::Mat& img, const Frame2d& f, const std::string& xlabel, const std::string& ylabel) {
  const double xmax = f.x0 + (f.right - f.left) / f.sx, ymax = f.y0 + (f.bottom - f.top) / f.sy;
  const double xs = NiceStep(xmax - f.x0, 6), ys = NiceStep(ymax - f.y0, 6);
  for (double x = std::ceil(f.x0 / xs) * xs; x <= xmax + 1e-9 * xs; x += xs) {
    const cv::Point p = f.Px(x, f.y0);
    cv::line(img, {p.x, f.top}, {p.x, f.bottom}, kGrid, 1);
    cv::line(img, {p.x, f.bottom}, {p.x, f.bottom + 5}, kBlack, 1);
    const std::string s = TickLabel(x, xs);
    int base = 0;
    const cv::Size ts = cv::getTextSize(s, kFont, 0.4, 1, &base);
    cv::putText(img, s, {p.x - ts.width / 2, f.bottom + 20}, kFont, 0.4, kBlack, 1, cv::LINE_AA);
  }
  for (double y = std::ceil(f.y0 / ys) * ys; y <= ymax + 1e-9 * ys; y += ys) {
    const cv::Point p = f.Px(f.x0, y);
    cv::line(img, {f.left, p.y}, {f.right, p.y}, kGrid, 1);
    cv::line(img, {f.left - 5, p.y}, {f.left, p.y}, kBlack, 1);
    const std::string s = TickLabel(y, ys);
    int base = 0;
    const cv::Size ts = cv::getTextSize(s, kFont, 0.4, 1, &base);
    cv::putText(img, s, {f.left - 8 - ts.width, p.y + ts.height / 2}, kFont, 0.4, kBlack, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {f.left, f.top}, {f.right, f.bottom}, kBlack, 1);
  int base = 0;
  const cv::Size xl = cv::getTextSize(xlabel, kFont, 0.5, 1, &base);
  cv::putText(img, xlabel, {(f.left + f.right - xl.width) / 2, f.bottom + 45}, kFont, 0.5, kBlack, 1, cv::LINE_AA);
  cv::putText(img, ylabel, {8, f.top - 8}, kFont, 0.5, kBlack, 1, cv::LINE_AA);
}

void DrawLegend(cv::Mat& img, const Frame2d& f, const std::vector<std::pair<std::string, cv::Scalar>>& entries) {
  int w = 0, base = 0;
  for (const auto& e : entries) w = std::max(w, cv::getTextSize(e.first, kFont, 0.45, 1, &base).width);
  const int box_w = w + 50, box_h = 20 * int(entries.size()) + 8;
  const cv::Point tl(f.right - box_w - 8, f.top + 8);
  cv::rectangle(img, tl, tl + cv::Point(box_w, box_h), kWhite, cv::FILLED);
  cv::rectangle(img, tl, tl + cv::Point(box_w, box_h), kBlack, 1);
  for (size_t k = 0; k < entries.size(); ++k) {
    const int y = tl.y + 16 + 20 * int(k);
    cv::line(img, {tl.x + 8, y - 4}, {tl.x + 36, y - 4}, entries[k].second, 2, cv::LINE_AA);
    cv::putText(img, entries[k].first, {tl.x + 42, y}, kFont, 0.45, kBlack, 1, cv::LINE_AA);
  }
}

void DrawTitle(cv::Mat& img, const std::string& title) {
  if (title.empty()) return;
  int base = 0;
  const cv::Size ts = cv::getTextSize(title, kFont, 0.55, 1, &base);
  cv::putText(img, title, {(img.cols - ts.width) / 2, 22}, kFont, 0.55, kBlack, 1, cv::LINE_AA);
}

void DrawPolyline(cv::Mat& img, const Frame2d& f, const std::vector<cv::Point2d>& pts, const cv::Scalar& color) {
  std::vector<cv::Point> px;
  px.reserve(pts.size());
  for (const auto& p : pts) px.push_back(f.Px(p.x, p.y));
  if (px.size() >= 2) cv::polylines(img, px, false, color, 2, cv::LINE_AA);
  if (!px.empty()) cv::circle(img, px.front(), 5, color, 2, cv::LINE_AA);
}

void WritePng(const std::string& path, const cv::Mat& img) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", img, bytes)) throw InputError(path, "PNG encoding failed");
  WriteFileAtomic(path, bytes.data(), bytes.size());
}

}  // namespace

void PlotOptions::Check() const {
  if (width_px < 200) throw ConfigError("must be >= 200 px, got " + std::to_string(width_px), "plot.width_px");
  if (height_px < 150) throw ConfigError("must be >= 150 px, got " + std::to_string(height_px), "plot.height_px");
}

std::pair<int, int> TopViewAxes(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
  for (const auto* v : {&a, &b})
    for (const auto& p : *v) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  if (!lo.allFinite()) return {0, 1};
  const Eigen::Vector3d ext = hi - lo;
  int drop = 0;  // the axis with the smallest extent (ties: the highest index is dropped)
  for (int k = 1; k < 3; ++k)
    if (ext(k) <= ext(drop)) drop = k;
  const int h = drop == 0 ? 1 : 0, v = drop == 2 ? 1 : 2;
  return {h, v};
}

std::pair<int, int> AxesViewedFrom(int up_axis) {
  switch (up_axis) {
    case 3:
      return {0, 1};
    case -3:
      return {1, 0};
    case 2:
      return {2, 0};
    case -2:
      return {0, 2};
    case 1:
      return {1, 2};
    case -1:
      return {2, 1};
  }
  throw ConfigError("must be +-1, +-2 or +-3, got " + std::to_string(up_axis), "plot.up_axis");
}

void WriteTrajectoryTopViewPng(const std::string& path, const std::vector<Eigen::Vector3d>& gt,
                               const std::vector<Eigen::Vector3d>& est, const PlotOptions& o) {
  o.Check();
  if (gt.empty() && est.empty()) throw InputError(path, "no trajectory points to plot");
  const auto [ah, av] = o.up_axis == 0 ? TopViewAxes(gt, est) : AxesViewedFrom(o.up_axis);
  std::vector<cv::Point2d> g2, e2;
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (const auto* src : {&gt, &est})
    for (const auto& p : *src) {
      if (!p.allFinite()) throw InputError(path, "non-finite trajectory position");
      (src == &gt ? g2 : e2).emplace_back(p(ah), p(av));
      xmin = std::min(xmin, p(ah));
      xmax = std::max(xmax, p(ah));
      ymin = std::min(ymin, p(av));
      ymax = std::max(ymax, p(av));
    }
  cv::Mat img(o.height_px, o.width_px, CV_8UC3, kWhite);
  Frame2d f{0, 0, 1, 1, kLeft, kTop, o.width_px - kRight, o.height_px - kBottom};
  const double pw = f.right - f.left, ph = f.bottom - f.top;
  const double rx = std::max(xmax - xmin, 1e-3), ry = std::max(ymax - ymin, 1e-3);
  const double s = 0.92 * std::min(pw / rx, ph / ry);  // equal scale, 4% margin each side
  f.sx = f.sy = s;
  f.x0 = 0.5 * (xmin + xmax) - 0.5 * pw / s;
  f.y0 = 0.5 * (ymin + ymax) - 0.5 * ph / s;
  const char* names[3] = {"x [m]", "y [m]", "z [m]"};
  DrawAxes(img, f, names[ah], names[av]);
  DrawPolyline(img, f, g2, kBlack);
  DrawPolyline(img, f, e2, kBlue);
  DrawLegend(img, f, {{"ground truth", kBlack}, {"estimate (aligned)", kBlue}});
  DrawTitle(img, o.title.empty() ? std::string("top view (") + "xyz"[ah] + "-" + "xyz"[av] + ")" : o.title);
  WritePng(path, img);
}

void WriteErrorOverTimePng(const std::string& path, const std::vector<double>& time_s,
                           const std::vector<double>& error_m, const PlotOptions& o, const std::string& error_label) {
  o.Check();
  if (time_s.empty() || time_s.size() != error_m.size())
    throw InputError(path, "error plot needs equal, non-zero numbers of stamps and errors (got " +
                               std::to_string(time_s.size()) + " and " + std::to_string(error_m.size()) + ")");
  std::vector<cv::Point2d> pts;
  double emax = 0;
  for (size_t k = 0; k < time_s.size(); ++k) {
    if (!std::isfinite(time_s[k]) || !std::isfinite(error_m[k])) throw InputError(path, "non-finite stamp or error");
    pts.emplace_back(time_s[k] - time_s.front(), error_m[k]);
    emax = std::max(emax, error_m[k]);
  }
  const double tmax = std::max(pts.back().x, 1e-3);
  cv::Mat img(o.height_px, o.width_px, CV_8UC3, kWhite);
  Frame2d f{0, 0, 1, 1, kLeft, kTop, o.width_px - kRight, o.height_px - kBottom};
  f.sx = (f.right - f.left) / tmax;
  const bool ref_line = std::isfinite(o.reference_line);
  if (ref_line) emax = std::max(emax, o.reference_line);
  f.sy = (f.bottom - f.top) / (1.1 * std::max(emax, 1e-6));
  DrawAxes(img, f, "time [s]", error_label);
  if (ref_line) {
    const int y = f.Px(0, o.reference_line).y;
    for (int x = f.left; x < f.right; x += 12) cv::line(img, {x, y}, {std::min(x + 6, f.right), y}, kBlue, 1);
  }
  std::vector<cv::Point> px;
  for (const auto& p : pts) px.push_back(f.Px(p.x, p.y));
  if (px.size() >= 2)
    cv::polylines(img, px, false, kRed, 2, cv::LINE_AA);
  else
    cv::circle(img, px.front(), 3, kRed, cv::FILLED);
  std::vector<std::pair<std::string, cv::Scalar>> legend = {{"translational error", kRed}};
  if (ref_line)
    legend.emplace_back(fmt::format("{} {:.4g}{}{}", o.reference_label, o.reference_line,
                                    o.reference_unit.empty() ? "" : " ", o.reference_unit),
                        kBlue);
  DrawLegend(img, f, legend);
  DrawTitle(img, o.title.empty() ? std::string("error over time") : o.title);
  WritePng(path, img);
}

void WriteAtePlots(const AteResult& ate, const std::string& top_view_path, const std::string& error_path,
                   const PlotOptions& options) {
  WriteTrajectoryTopViewPng(top_view_path, ate.ground_truth_m, ate.estimate_aligned_m, options);
  WriteErrorOverTimePng(error_path, ate.stamp_s, ate.trans_error_m, options, "ATE [m]");
}

}  // namespace recon
