#include "pipeline/calib/extrinsic_calibration.h"

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <ceres/cubic_interpolation.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/calib/dlt.h"
#include "pipeline/core/error.h"
#include "pipeline/sources/range_image.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

double Quantile(std::vector<float> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

Eigen::Matrix3d RotationFromAngleAxis(const Eigen::Vector3d& aa) {
  const double a = aa.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, aa / a).toRotationMatrix();
}

// p_cam = Rd (R0 p) + t; the parameters (Rd as angle-axis, t) of a transform near T0.
Eigen::Matrix4d Compose(const Eigen::Matrix4d& T0, const double* aa, const double* t) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = RotationFromAngleAxis(Eigen::Vector3d(aa[0], aa[1], aa[2])) * T0.topLeftCorner<3, 3>();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(t[0], t[1], t[2]);
  return T;
}

// Edge distance of a laser point under T (nearest pixel), capped; false when not in front / not in the image.
Intrinsics ScaledCamera(Intrinsics k, double focal_scale) {
  k.fx *= focal_scale;
  k.fy *= focal_scale;
  return k;
}

bool DistanceAt(const CalibrationFrame& f, const Eigen::Matrix4d& T, const Eigen::Vector3d& p, double min_depth,
                double* d, Eigen::Vector2d* uv = nullptr, double focal_scale = 1) {
  const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * p + T.topRightCorner<3, 1>();
  if (q.z() < min_depth) return false;
  const Eigen::Vector2d px = ScaledCamera(f.camera, focal_scale).Project(q);
  const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
  if (u < 0 || v < 0 || u >= f.distance_px.cols || v >= f.distance_px.rows) return false;
  *d = f.distance_px.at<float>(v, u);
  if (uv) *uv = px;
  return true;
}

// Mean capped edge distance over the frame's laser edges; points out of view count as the cap when
// they were in view at T_ref (so a transform cannot win by pushing points out of the image).
double FrameScore(const CalibrationFrame& f, const std::vector<int>& used, const Eigen::Matrix4d& T, double cap,
                  double min_depth, double focal_scale = 1) {
  double sum = 0;
  for (int i : used) {
    double d = 0;
    sum += DistanceAt(f, T, f.laser_edges[i].point, min_depth, &d, nullptr, focal_scale) ? std::min(d, cap) : cap;
  }
  return used.empty() ? cap : sum / static_cast<double>(used.size());
}

std::vector<int> InView(const CalibrationFrame& f, const Eigen::Matrix4d& T, double min_depth, double focal_scale = 1) {
  std::vector<int> used;
  for (size_t i = 0; i < f.laser_edges.size(); ++i) {
    double d = 0;
    if (DistanceAt(f, T, f.laser_edges[i].point, min_depth, &d, nullptr, focal_scale))
      used.push_back(static_cast<int>(i));
  }
  return used;
}

using Interp = ceres::BiCubicInterpolator<ceres::Grid2D<float, 1>>;

struct EdgeResidual {
  EdgeResidual(const Eigen::Vector3d& rotated, const Intrinsics& K, const Interp* dt, double cap)
      : p(rotated), K(K), dt(dt), cap(cap) {}
  template <typename T> bool operator()(const T* aa, const T* t, const T* focal_scale, T* r) const {
    const T x[3] = {T(p.x()), T(p.y()), T(p.z())};
    T q[3];
    ceres::AngleAxisRotatePoint(aa, x, q);
    for (int i = 0; i < 3; ++i) q[i] += t[i];
    if (q[2] < T(0.1)) {
      r[0] = T(cap);
      return true;
    }
    const T u = focal_scale[0] * K.fx * q[0] / q[2] + K.cx, v = focal_scale[0] * K.fy * q[1] / q[2] + K.cy;
    if (u < T(0) || v < T(0) || u > T(K.width - 1) || v > T(K.height - 1)) {
      r[0] = T(cap);
      return true;
    }
    dt->Evaluate(v, u, r);
    return true;
  }
  Eigen::Vector3d p;
  Intrinsics K;
  const Interp* dt;
  double cap;
};

struct TranslationPrior {
  Eigen::Vector3d t0;
  double w;
  template <typename T> bool operator()(const T* t, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = T(w) * (t[k] - T(t0(k)));
    return true;
  }
};

// One Ceres solve at one scale over the given frames; returns the Hessian J^T J (7x7: aa, t, focal scale;
// the focal row and column are zero unless *focal_scale is estimated) and the residual count / sum of
// squares through the out-parameters. focal_scale: in/out, estimated when estimate_focal.
Eigen::Matrix4d SolveScale(const std::vector<CalibrationFrame>& frames, const std::vector<int>& which,
                           const Eigen::Matrix4d& T0, double scale, const ExtrinsicCalibrationOptions& o,
                           bool fix_translation, const Eigen::Vector3d& t_prior, Eigen::Matrix<double, 7, 7>* H,
                           int* count, double* sum_sq, double* focal_scale, bool estimate_focal) {
  const double cap = 3 * scale;
  std::vector<cv::Mat> capped(frames.size());
  std::vector<std::unique_ptr<ceres::Grid2D<float, 1>>> grids(frames.size());
  std::vector<std::unique_ptr<Interp>> interps(frames.size());
  double aa[3] = {0, 0, 0};
  double t[3] = {T0(0, 3), T0(1, 3), T0(2, 3)};
  double fs[1] = {*focal_scale};
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::CauchyLoss loss(scale);
  int n = 0;
  for (int fi : which) {
    const CalibrationFrame& f = frames[fi];
    capped[fi] = cv::min(f.distance_px, cap);
    grids[fi] =
        std::make_unique<ceres::Grid2D<float, 1>>(capped[fi].ptr<float>(), 0, capped[fi].rows, 0, capped[fi].cols);
    interps[fi] = std::make_unique<Interp>(*grids[fi]);
    for (int i : InView(f, T0, o.min_depth_m, *focal_scale)) {
      const Eigen::Vector3d rp = T0.topLeftCorner<3, 3>() * f.laser_edges[i].point;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<EdgeResidual, 1, 3, 3, 1>(
                                   new EdgeResidual(rp, f.camera, interps[fi].get(), cap)),
                               &loss, aa, t, fs);
      ++n;
    }
  }
  *count = n;
  if (fix_translation && n > 0) problem.SetParameterBlockConstant(t);
  if (!estimate_focal && n > 0) problem.SetParameterBlockConstant(fs);
  if (!fix_translation && o.translation_prior_m > 0 && n > 0) {
    const double w = std::sqrt(static_cast<double>(n)) / o.translation_prior_m;
    const Eigen::Vector3d t_start = t_prior;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<TranslationPrior, 3, 3>(new TranslationPrior{t_start, w}),
                             nullptr, t);
  }
  if (n < 7) {
    H->setZero();
    *sum_sq = 0;
    return T0;
  }
  ceres::Solver::Options so;
  so.max_num_iterations = o.max_iterations;
  so.linear_solver_type = ceres::DENSE_QR;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (fix_translation) problem.SetParameterBlockVariable(t);  // the Hessian covers all six parameters
  ceres::CRSMatrix J;
  std::vector<double> res;
  double cost = 0;
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = {aa, t};
  if (estimate_focal) eo.parameter_blocks.push_back(fs);
  problem.Evaluate(eo, &cost, &res, nullptr, &J);
  Eigen::MatrixXd Jd = Eigen::MatrixXd::Zero(J.num_rows, 7);
  for (int r = 0; r < J.num_rows; ++r)
    for (int k = J.rows[r]; k < J.rows[r + 1]; ++k) Jd(r, J.cols[k]) = J.values[k];
  *H = Jd.transpose() * Jd;
  *sum_sq = 2 * cost;
  *focal_scale = fs[0];
  return Compose(T0, aa, t);
}

void FillFrameResiduals(const CalibrationFrame& f, const Eigen::Matrix4d& initial, const Eigen::Matrix4d& T,
                        double fine, const ExtrinsicCalibrationOptions& o, CalibrationFrameResult* r,
                        double focal_scale = 1) {
  r->name = f.name;
  const std::vector<int> used0 = InView(f, initial, o.min_depth_m);
  r->initial_mean_distance_px = FrameScore(f, used0, initial, 3 * fine, o.min_depth_m);
  const std::vector<int> used = InView(f, T, o.min_depth_m, focal_scale);
  r->laser_edges_in_view = static_cast<int>(used.size());
  r->final_mean_distance_px = FrameScore(f, used, T, 3 * fine, o.min_depth_m, focal_scale);
  int inl = 0;
  for (int i : used) {
    double d = 0;
    if (DistanceAt(f, T, f.laser_edges[i].point, o.min_depth_m, &d, nullptr, focal_scale) && d <= fine) ++inl;
  }
  r->inlier_share = used.empty() ? 0 : static_cast<double>(inl) / static_cast<double>(used.size());
}

// Nearest edge pixel of every pixel (DIST_LABEL_PIXEL labels, mapped to coordinates).
struct NearestEdge {
  cv::Mat labels;
  std::vector<cv::Point> pixel_of_label;
  explicit NearestEdge(const cv::Mat& edges) {
    cv::Mat dist;
    cv::distanceTransform(255 - edges, dist, labels, cv::DIST_L2, 5, cv::DIST_LABEL_PIXEL);
    pixel_of_label.assign(1, cv::Point(-1, -1));
    // Labels are assigned to the zero pixels of the source in row-major order, starting at 1.
    for (int v = 0; v < edges.rows; ++v)
      for (int u = 0; u < edges.cols; ++u)
        if (edges.at<uint8_t>(v, u)) pixel_of_label.emplace_back(u, v);
  }
  bool Find(const Eigen::Vector2d& p, Eigen::Vector2d* q) const {
    const int u = static_cast<int>(std::lround(p.x())), v = static_cast<int>(std::lround(p.y()));
    if (u < 0 || v < 0 || u >= labels.cols || v >= labels.rows) return false;
    const int l = labels.at<int>(v, u);
    if (l <= 0 || l >= static_cast<int>(pixel_of_label.size())) return false;
    *q = Eigen::Vector2d(pixel_of_label[l].x, pixel_of_label[l].y);
    return true;
  }
};

void AddMatches(const CalibrationFrame& f, const Eigen::Matrix4d& T, const ExtrinsicCalibrationOptions& o, double gate,
                CalibrationFrameResult* r, double focal_scale = 1) {
  const NearestEdge ne(f.edges);
  const Intrinsics K = ScaledCamera(f.camera, focal_scale);
  for (int i : InView(f, T, o.min_depth_m, focal_scale)) {
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * f.laser_edges[i].point + T.topRightCorner<3, 1>();
    const Eigen::Vector2d uv = K.Project(q);
    Eigen::Vector2d e;
    if (ne.Find(uv, &e) && (e - uv).norm() <= gate) r->matches.emplace_back(uv, e);
  }
}

}  // namespace

void ExtrinsicCalibrationOptions::Check(const std::string& prefix) const {
  if (method != "edges" && method != "paper" && method != "mi")
    throw ConfigError("must be edges, paper or mi", prefix + "method");
  if (focal != "auto" && focal != "fixed" && focal != "estimated")
    throw ConfigError("must be auto, fixed or estimated", prefix + "focal");
  if (method != "edges" && focal == "estimated")
    throw ConfigError("only method: edges estimates the focal length (use focal: fixed)", prefix + "focal");
  if (method == "mi" && mi_range_deg > 0 && mi_step_deg > mi_range_deg)
    throw ConfigError("must not exceed mi_range_deg", prefix + "mi_step_deg");
  if (method == "mi" && mi_translation_range_m > 0 && mi_translation_step_m > mi_translation_range_m)
    throw ConfigError("must not exceed mi_translation_range_m", prefix + "mi_translation_step_m");
  if (scales_px.empty()) throw ConfigError("needs at least one scale", prefix + "scales_px");
  for (double s : scales_px)
    if (!(s > 0)) throw ConfigError("scales must be > 0 px", prefix + "scales_px");
  if (coarse_range_deg > 0 && coarse_step_deg > coarse_range_deg)
    throw ConfigError("must not exceed coarse_range_deg", prefix + "coarse_step_deg");
}

double RotationErrorDeg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d R = a.topLeftCorner<3, 3>() * b.topLeftCorner<3, 3>().transpose();
  return std::acos(std::clamp((R.trace() - 1) / 2, -1.0, 1.0)) / kDeg;
}
double TranslationErrorM(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  return (a.topRightCorner<3, 1>() - b.topRightCorner<3, 1>()).norm();
}

Eigen::Matrix4d PerturbExtrinsic(const Eigen::Matrix4d& T, double roll_deg, double pitch_deg, double yaw_deg,
                                 double x_m, double y_m, double z_m) {
  Eigen::Matrix4d d = Eigen::Matrix4d::Identity();
  d.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(pitch_deg * kDeg, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  d.topRightCorner<3, 1>() = Eigen::Vector3d(x_m, y_m, z_m);
  return T * d;
}

namespace {

// The image half of a frame: undistorted grey image, Canny edges, their distance transform, gradient angles.
void PrepareImage(const std::string& name, const cv::Mat& image, const Intrinsics& camera,
                  const ExtrinsicCalibrationOptions& o, CalibrationFrame* out) {
  CalibrationFrame& f = *out;
  f.name = name;
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else
    grey = image;
  f.camera = camera;
  if (f.camera.width <= 0 || f.camera.height <= 0) {
    f.camera.width = grey.cols;
    f.camera.height = grey.rows;
  }
  if (grey.cols != f.camera.width || grey.rows != f.camera.height)
    throw InputError(name, "image is " + std::to_string(grey.cols) + "x" + std::to_string(grey.rows) + ", the camera " +
                               std::to_string(f.camera.width) + "x" + std::to_string(f.camera.height));
  if (f.camera.HasDistortion()) {
    const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
    cv::Mat D(1, 5, CV_64F);
    for (int i = 0; i < 5; ++i) D.at<double>(i) = camera.distortion[i];
    cv::undistort(grey, f.grey, K, D, K);
    f.camera.distortion = {0, 0, 0, 0, 0};
  } else {
    f.grey = grey.clone();
  }
  cv::Mat blurred;
  if (o.blur_sigma_px > 0)
    cv::GaussianBlur(f.grey, blurred, cv::Size(0, 0), o.blur_sigma_px);
  else
    blurred = f.grey;
  cv::Mat dx, dy;
  cv::Sobel(blurred, dx, CV_16S, 1, 0, 3);
  cv::Sobel(blurred, dy, CV_16S, 0, 1, 3);
  cv::Mat fx, fy, mag;
  dx.convertTo(fx, CV_32F);
  dy.convertTo(fy, CV_32F);
  cv::cartToPolar(fx, fy, mag, f.gradient_angle);
  std::vector<float> m;
  m.reserve(mag.total() / 4 + 1);
  for (int v = 0; v < mag.rows; v += 2)
    for (int u = 0; u < mag.cols; u += 2) m.push_back(mag.at<float>(v, u));
  const double high = std::max(1.0, Quantile(m, o.canny_high_quantile));
  cv::Canny(dx, dy, f.edges, o.canny_low_ratio * high, high, true);
  cv::distanceTransform(255 - f.edges, f.distance_px, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  if (o.density_window_px > 0) {
    cv::Mat local;
    const int w = std::max(3, static_cast<int>(std::lround(o.density_window_px)) | 1);
    cv::blur(f.distance_px, local, cv::Size(w, w));
    std::vector<float> all(f.distance_px.begin<float>(), f.distance_px.end<float>());
    const double median = std::max(1.0, Quantile(all, 0.5));
    f.distance_px = f.distance_px / cv::max(local, 1.0) * median;
  }
}

// Depth-discontinuity edge points of an organised grid of sensor points (range_m, valid, points as in
// RangeImage); keep_points also lists every valid point (for the projection pictures).
void AddRangeEdges(const RangeImage& ri, double jump_m, double along_ratio, double across_ratio, bool keep_points,
                   CalibrationFrame* out) {
  CalibrationFrame& f = *out;
  for (int r = 0; r < ri.rows(); ++r) {
    for (int c = 0; c < ri.cols(); ++c) {
      if (!ri.valid.at<uint8_t>(r, c)) continue;
      const float range = ri.range_m.at<float>(r, c);
      const cv::Vec3f p = ri.points.at<cv::Vec3f>(r, c);
      if (keep_points) {
        f.laser_points.emplace_back(p[0], p[1], p[2]);
        f.laser_range.push_back(range);
      }
      // Along a scan line any jump counts; across lines only a larger one (edge_jump_ratio_across_lines):
      // on a multi-beam sensor neighbouring rings hit the ground metres apart.
      double best = 0;
      int best_r = -1, best_c = -1;
      const int nbr[4][2] = {{r, c - 1}, {r, c + 1}, {r - 1, c}, {r + 1, c}};
      for (int k = 0; k < 4; ++k) {
        const int nr = nbr[k][0], nc = nbr[k][1];
        if (k >= 2 && across_ratio <= 0) break;
        if (nr < 0 || nc < 0 || nr >= ri.rows() || nc >= ri.cols() || !ri.valid.at<uint8_t>(nr, nc)) continue;
        const double ratio = k < 2 ? along_ratio : across_ratio;
        const double jump = ri.range_m.at<float>(nr, nc) - range;
        if (jump >= std::max(jump_m, ratio * range) && jump > best) {
          best = jump;
          best_r = nr;
          best_c = nc;
        }
      }
      if (best_c >= 0) {
        // The silhouette lies between the two beams: place the edge point halfway, at the foreground range
        // (the foreground beam alone would sit inside the object by half a beam spacing on average).
        const cv::Vec3f q = ri.points.at<cv::Vec3f>(best_r, best_c);
        const Eigen::Vector3d pf(p[0], p[1], p[2]), pb(q[0], q[1], q[2]);
        const Eigen::Vector3d mid = (pf.normalized() + pb.normalized()).normalized() * pf.norm();
        f.laser_edges.push_back({mid, pb});
      }
    }
  }
}

}  // namespace

ExtrinsicCalibrationOptions DepthSensorOptions(const ExtrinsicCalibrationOptions& o) {
  ExtrinsicCalibrationOptions d = o;
  d.min_depth_m = o.depth_min_m;
  if (d.focal == "auto") d.focal = o.method == "edges" ? "estimated" : "fixed";
  return d;
}

CalibrationFrame PrepareDepthCalibrationFrame(const std::string& name, const cv::Mat& image, const Intrinsics& camera,
                                              const cv::Mat& depth_m, const Intrinsics& depth_camera,
                                              const ExtrinsicCalibrationOptions& o) {
  CalibrationFrame f;
  PrepareImage(name, image, camera, o, &f);
  if (depth_m.type() != CV_32FC1) throw InputError(name, "depth must be CV_32FC1 metres");
  // The depth image as an organised grid of depth-camera points; the jump is measured in depth (z), which for
  // neighbouring pixels differs from the range by a factor that cancels in the ratio test.
  RangeImage ri;
  ri.layout = "depth";
  ri.range_m = cv::Mat::zeros(depth_m.size(), CV_32FC1);
  ri.valid = cv::Mat::zeros(depth_m.size(), CV_8UC1);
  ri.points = cv::Mat::zeros(depth_m.size(), CV_32FC3);
  for (int v = 0; v < depth_m.rows; ++v)
    for (int u = 0; u < depth_m.cols; ++u) {
      const float z = depth_m.at<float>(v, u);
      if (!(z > 0) || !std::isfinite(z)) continue;
      const Eigen::Vector3d p = depth_camera.Backproject(u, v, z);
      ri.range_m.at<float>(v, u) = z;
      ri.valid.at<uint8_t>(v, u) = 255;
      ri.points.at<cv::Vec3f>(v, u) = cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()), z);
    }
  AddRangeEdges(ri, o.depth_edge_jump_m, o.depth_edge_jump_ratio, o.depth_edge_jump_ratio, false, &f);
  return f;
}

CalibrationFrame PrepareCalibrationFrame(const std::string& name, const cv::Mat& image, const Intrinsics& camera,
                                         const LaserScan& scan, const LaserImageOptions& laser,
                                         const ExtrinsicCalibrationOptions& o) {
  CalibrationFrame f;
  PrepareImage(name, image, camera, o, &f);
  const RangeImage ri = BuildRangeImage(scan, laser, name);
  AddRangeEdges(ri, o.edge_jump_m, o.edge_jump_ratio, o.edge_jump_ratio_across_lines, true, &f);
  if (o.method == "mi" && scan.intensity.size() == scan.size()) {
    for (size_t i = 0; i < scan.size(); ++i) {
      if (!scan.valid.empty() && !scan.valid[i]) continue;
      f.intensity_points.push_back(scan.points[i]);
      f.intensity.push_back(scan.intensity[i]);
    }
  }
  if (o.method == "paper") {
    const cv::Mat ba = BearingAngleToU8(BearingAngleImage(ri.points, ri.valid));
    std::vector<cv::Point2f> corners;
    cv::goodFeaturesToTrack(ba, corners, o.harris_max_corners, o.harris_quality, 3, ri.valid, 3, true, 0.04);
    for (const auto& c : corners) {
      const int u = static_cast<int>(std::lround(c.x)), v = static_cast<int>(std::lround(c.y));
      if (u < 0 || v < 0 || u >= ri.cols() || v >= ri.rows() || !ri.valid.at<uint8_t>(v, u)) continue;
      const cv::Vec3f p = ri.points.at<cv::Vec3f>(v, u);
      f.laser_corners.emplace_back(p[0], p[1], p[2]);
    }
  }
  return f;
}

CalibrationResult CalibrateExtrinsics(const std::vector<CalibrationFrame>& frames, const Eigen::Matrix4d& initial,
                                      const ExtrinsicCalibrationOptions& o) {
  if (o.method == "mi") return CalibrateMutualInformation(frames, initial, o);
  return o.method == "paper" ? CalibratePaper(frames, initial, o) : CalibrateEdges(frames, initial, o);
}

CalibrationResult CalibrateEdges(const std::vector<CalibrationFrame>& frames, const Eigen::Matrix4d& initial,
                                 const ExtrinsicCalibrationOptions& o) {
  o.Check();
  CalibrationResult res;
  res.method = "edges";
  res.initial = initial;
  Eigen::Matrix4d T = initial;
  std::vector<int> all(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) all[i] = static_cast<int>(i);
  const bool estimate_focal = o.focal == "estimated";
  res.focal_estimated = estimate_focal;
  double focal_scale = 1;

  // Coarse focal search (1% steps, the start's pose), then a coarse rotation grid about the laser origin
  // (translation kept), scored on the points in view at the start.
  const double coarse_cap = 3 * o.scales_px.front();
  std::vector<std::vector<int>> used0(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) used0[i] = InView(frames[i], initial, o.min_depth_m);
  const auto total_score = [&](const Eigen::Matrix4d& Tc, double fs) {
    double sum = 0;
    for (size_t i = 0; i < frames.size(); ++i)
      sum += FrameScore(frames[i], used0[i], Tc, coarse_cap, o.min_depth_m, fs);
    return sum;
  };
  if (estimate_focal && o.focal_search > 0) {
    double best = 1e300;
    const int m = static_cast<int>(std::lround(o.focal_search * 100));
    for (int k = -m; k <= m; ++k) {
      const double fsk = 1 + 0.01 * k;
      const double sc = total_score(initial, fsk);
      if (sc < best - 1e-12) {
        best = sc;
        focal_scale = fsk;
      }
    }
  }
  if (o.coarse_range_deg > 0) {
    const int n = static_cast<int>(std::floor(o.coarse_range_deg / o.coarse_step_deg + 1e-9));
    for (double step : {o.coarse_step_deg, o.coarse_step_deg / 4}) {
      const Eigen::Matrix4d centre = T;
      const int m = step == o.coarse_step_deg ? n : 4;
      double best = 1e300;
      Eigen::Matrix4d best_T = centre;
      for (int a = -m; a <= m; ++a)
        for (int b = -m; b <= m; ++b)
          for (int c = -m; c <= m; ++c) {
            const double aa[3] = {a * step * kDeg, b * step * kDeg, c * step * kDeg};
            const double t[3] = {centre(0, 3), centre(1, 3), centre(2, 3)};
            const Eigen::Matrix4d Tc = Compose(centre, aa, t);
            const double s = total_score(Tc, focal_scale);
            // Strict improvement: on ties the first grid point in loop order wins (deterministic).
            if (s < best - 1e-12) {
              best = s;
              best_T = Tc;
            }
          }
      T = best_T;
    }
  }

  Eigen::Matrix<double, 7, 7> H7 = Eigen::Matrix<double, 7, 7>::Zero();
  int count = 0;
  double sum_sq = 0;
  const Eigen::Vector3d t_start = initial.topRightCorner<3, 1>();
  for (size_t k = 0; k < o.scales_px.size(); ++k)
    T = SolveScale(frames, all, T, o.scales_px[k], o, static_cast<int>(k) < o.rotation_only_scales, t_start, &H7,
                   &count, &sum_sq, &focal_scale, estimate_focal);
  res.camera_from_lidar = T;
  res.focal_scale = focal_scale;
  res.residuals = count;
  res.rms_residual_px = count > 0 ? std::sqrt(sum_sq / count) : 0;
  if (count < 12) {
    res.status = "too few laser edge points in view (" + std::to_string(count) + ")";
    res.warnings.push_back(res.status);
    res.camera_from_lidar = initial;
    return res;
  }
  res.converged = true;
  res.status = "ok";

  // Uncertainty: covariance = s^2 H^-1 (pseudo-inverse for rank-deficient H; the focal scale, when estimated,
  // is the seventh parameter).
  const int np = estimate_focal ? 7 : 6;
  const Eigen::MatrixXd Hn = H7.topLeftCorner(np, np);
  const double s2 = sum_sq / std::max(1, count - np);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Hn);
  Eigen::MatrixXd Hinv = Eigen::MatrixXd::Zero(np, np);
  const double lmax = std::max(1e-300, es.eigenvalues().maxCoeff());
  for (int k = 0; k < np; ++k)
    if (es.eigenvalues()(k) > 1e-12 * lmax)
      Hinv += es.eigenvectors().col(k) * es.eigenvectors().col(k).transpose() / es.eigenvalues()(k);
  const Eigen::MatrixXd cov = s2 * Hinv;
  for (int k = 0; k < 6; ++k) res.stddev[k] = std::sqrt(std::max(0.0, cov(k, k))) / (k < 3 ? kDeg : 1.0);
  if (estimate_focal) res.focal_scale_stddev = std::sqrt(std::max(0.0, cov(6, 6)));
  const Eigen::Matrix<double, 6, 6> H = H7.topLeftCorner<6, 6>();

  // Unconstrained directions: rotations scaled by the median edge depth so both halves are in metres.
  std::vector<float> depths;
  for (const auto& f : frames)
    for (int i : InView(f, T, o.min_depth_m, focal_scale))
      depths.push_back(
          static_cast<float>((T.topLeftCorner<3, 3>() * f.laser_edges[i].point + T.topRightCorner<3, 1>()).z()));
  const double D = std::max(0.1, Quantile(depths, 0.5));
  Eigen::Matrix<double, 6, 6> S = Eigen::Matrix<double, 6, 6>::Identity();
  for (int k = 0; k < 3; ++k) S(k, k) = 1.0 / D;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> en(S * H * S);
  const double nmax = std::max(1e-300, en.eigenvalues().maxCoeff());
  static const char* kNames[6] = {"rotation about camera x",    "rotation about camera y",
                                  "rotation about camera z",    "translation along camera x",
                                  "translation along camera y", "translation along camera z"};
  for (int k = 0; k < 6; ++k) res.constraint_ratios[k] = en.eigenvalues()(k) / nmax;
  for (int k = 0; k < 6; ++k) {
    if (en.eigenvalues()(k) >= o.unconstrained_ratio * nmax) continue;
    const Eigen::Matrix<double, 6, 1> v = en.eigenvectors().col(k);
    int j = 0;
    v.cwiseAbs().maxCoeff(&j);
    res.warnings.push_back("the scene does not constrain a direction (mostly " + std::string(kNames[j]) +
                           "; normalised Hessian eigenvalue " + std::to_string(en.eigenvalues()(k) / nmax) +
                           " of the largest)");
  }

  const double fine = o.scales_px.back();
  for (size_t i = 0; i < frames.size(); ++i) {
    CalibrationFrameResult fr;
    FillFrameResiduals(frames[i], initial, T, fine, o, &fr, focal_scale);
    if (frames.size() > 1) {
      Eigen::Matrix<double, 7, 7> Hi;
      int ci = 0;
      double si = 0, fsi = focal_scale;
      const Eigen::Matrix4d Ti =
          SolveScale(frames, {static_cast<int>(i)}, T, fine, o, false, t_start, &Hi, &ci, &si, &fsi, false);
      fr.alone_rotation_deg = RotationErrorDeg(Ti, T);
      fr.alone_translation_m = TranslationErrorM(Ti, T);
    }
    AddMatches(frames[i], T, o, fine, &fr, focal_scale);
    res.frames.push_back(std::move(fr));
  }
  return res;
}

CalibrationResult CalibratePaper(const std::vector<CalibrationFrame>& frames, const Eigen::Matrix4d& initial,
                                 const ExtrinsicCalibrationOptions& o) {
  o.Check();
  CalibrationResult res;
  res.method = "paper";
  res.initial = initial;
  res.camera_from_lidar = initial;
  std::vector<Eigen::Vector3d> X_all;
  std::vector<Eigen::Vector2d> x_all;
  std::vector<int> frame_of_pair;
  const Eigen::Matrix3d R0 = initial.topLeftCorner<3, 3>();
  const Eigen::Vector3d t0 = initial.topRightCorner<3, 1>();
  for (size_t fi = 0; fi < frames.size(); ++fi) {
    const CalibrationFrame& f = frames[fi];
    const NearestEdge ne(f.edges);
    // Image Harris corners (the thesis' second feature set) for the laser corners.
    std::vector<cv::Point2f> img_corners;
    cv::goodFeaturesToTrack(f.grey, img_corners, o.harris_max_corners, o.harris_quality, 5, cv::noArray(), 3, true,
                            0.04);
    // Laser features projected with the start: edges (with the projected depth-gradient direction) and corners.
    struct Src {
      Eigen::Vector3d X;
      Eigen::Vector2d s;
      Eigen::Vector2d dir;  // unit image direction from the edge towards its background (zero for corners)
      bool corner;
    };
    std::vector<Src> src;
    auto project = [&](const Eigen::Vector3d& X, Eigen::Vector2d* uv) {
      const Eigen::Vector3d q = R0 * X + t0;
      if (q.z() < o.min_depth_m) return false;
      *uv = f.camera.Project(q);
      return f.camera.InImage(uv->x(), uv->y());
    };
    for (const auto& e : f.laser_edges) {
      Eigen::Vector2d a, b;
      if (!project(e.point, &a)) continue;
      const Eigen::Vector3d qb = R0 * e.background + t0;
      Eigen::Vector2d dir = Eigen::Vector2d::Zero();
      if (qb.z() > 0.1) {
        b = f.camera.Project(qb);
        if ((b - a).norm() > 1e-9) dir = (b - a).normalized();
      }
      src.push_back({e.point, a, dir, false});
    }
    for (const auto& c : f.laser_corners) {
      Eigen::Vector2d a;
      if (project(c, &a)) src.push_back({c, a, Eigen::Vector2d::Zero(), true});
    }
    if (src.size() < 8) continue;
    Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
    double gate = o.icp_max_distance_px;
    std::vector<Eigen::Vector2d> s_used, t_used;
    std::vector<Eigen::Vector3d> X_used;
    for (int it = 0; it < o.icp_iterations; ++it) {
      std::vector<Eigen::Vector2d> s, t;
      std::vector<double> w, dists;
      std::vector<Eigen::Vector3d> X;
      for (const Src& p : src) {
        const Eigen::Vector2d x = ApplyHomography(H, p.s);
        Eigen::Vector2d target;
        double weight = 1;
        if (p.corner) {
          double best = 1e300;
          for (const auto& c : img_corners) {
            const double d = (Eigen::Vector2d(c.x, c.y) - x).squaredNorm();
            if (d < best) {
              best = d;
              target = Eigen::Vector2d(c.x, c.y);
            }
          }
          if (best == 1e300) continue;
        } else {
          if (!ne.Find(x, &target)) continue;
          // w_i: agreement of the image gradient orientation with the projected depth gradient (Dahinden).
          const float ang = f.gradient_angle.at<float>(static_cast<int>(target.y()), static_cast<int>(target.x()));
          const Eigen::Vector2d g(std::cos(ang), std::sin(ang));
          weight = p.dir.squaredNorm() > 0 ? std::abs(g.dot(p.dir)) : 0.5;
        }
        const double d = (target - x).norm();
        if (d > gate || weight <= 0.05) continue;
        s.push_back(p.s);
        t.push_back(target);
        w.push_back(weight);
        X.push_back(p.X);
        dists.push_back(d);
      }
      if (s.size() < 8) break;
      const auto Hn = WeightedHomographyDlt(s, t, w);
      if (!Hn) break;
      const double change = (*Hn / (*Hn)(2, 2) - H / H(2, 2)).norm();
      H = *Hn;
      s_used = s;
      t_used = t;
      X_used = X;
      std::vector<float> df(dists.begin(), dists.end());
      gate = std::max(2 * o.ransac_reprojection_px, std::min(gate, 2.5 * Quantile(df, 0.5)));
      if (change < 1e-6) break;
    }
    for (size_t i = 0; i < X_used.size(); ++i) {
      X_all.push_back(X_used[i]);
      x_all.push_back(t_used[i]);
      frame_of_pair.push_back(static_cast<int>(fi));
    }
  }
  res.residuals = static_cast<int>(X_all.size());
  if (X_all.size() < 12) {
    res.status = "too few registered 2-D/3-D pairs (" + std::to_string(X_all.size()) + ")";
    res.warnings.push_back(res.status);
    return res;
  }
  // Projection matrix by DLT, R and C from it (the thesis' result), used to start RANSAC PnP.
  Eigen::Matrix4d T_dlt = initial;
  if (const auto P = ProjectionMatrixDlt(X_all, x_all)) {
    T_dlt = DecomposeProjectionMatrix(*P).camera_from_sensor();
  } else {
    res.warnings.push_back("projection-matrix DLT failed (degenerate pairs); RANSAC starts from the initial guess");
  }
  std::vector<cv::Point3f> obj;
  std::vector<cv::Point2f> img;
  for (size_t i = 0; i < X_all.size(); ++i) {
    obj.emplace_back(X_all[i].x(), X_all[i].y(), X_all[i].z());
    img.emplace_back(x_all[i].x(), x_all[i].y());
  }
  const Intrinsics& K = frames.front().camera;
  const cv::Matx33d Kc(K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1);
  // Start RANSAC from the DLT when it is in front of the camera, else from the initial guess.
  const bool dlt_ok = RotationErrorDeg(T_dlt, initial) < 30;
  const Eigen::Matrix4d start = dlt_ok ? T_dlt : initial;
  if (!dlt_ok) res.warnings.push_back("projection-matrix DLT is more than 30 deg from the start; not used");
  cv::Mat Rm(3, 3, CV_64F), rvec, tvec(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) Rm.at<double>(r, c) = start(r, c);
    tvec.at<double>(r) = start(r, 3);
  }
  cv::Rodrigues(Rm, rvec);
  std::vector<int> inliers;
  const bool ok =
      cv::solvePnPRansac(obj, img, Kc, cv::noArray(), rvec, tvec, true, o.ransac_iterations,
                         static_cast<float>(o.ransac_reprojection_px), 0.999, inliers, cv::SOLVEPNP_ITERATIVE);
  if (!ok || inliers.size() < 6) {
    res.status = "RANSAC PnP found no consensus";
    res.warnings.push_back(res.status);
    res.camera_from_lidar = T_dlt;
    return res;
  }
  cv::Rodrigues(rvec, Rm);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T(r, c) = Rm.at<double>(r, c);
    T(r, 3) = tvec.at<double>(r);
  }
  res.camera_from_lidar = T;
  res.converged = true;
  res.status = "ok: " + std::to_string(inliers.size()) + " of " + std::to_string(obj.size()) + " pairs inliers";
  double ss = 0;
  for (int i : inliers) {
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * X_all[i] + T.topRightCorner<3, 1>();
    ss += (K.Project(q) - x_all[i]).squaredNorm();
  }
  res.rms_residual_px = std::sqrt(ss / static_cast<double>(inliers.size()));
  const double fine = o.scales_px.back();
  res.frames.resize(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) FillFrameResiduals(frames[i], initial, T, fine, o, &res.frames[i]);
  for (int i : inliers) {
    const int fi = frame_of_pair[i];
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * X_all[i] + T.topRightCorner<3, 1>();
    res.frames[fi].matches.emplace_back(K.Project(q), x_all[i]);
  }
  return res;
}

namespace {

// One frame as mi scores it: the laser points within mi_max_range_m that may enter the view during the search,
// their intensity bins (rank over the frame's points within range, ties sharing a rank, so any intensity scale
// and distribution bins alike) and the image as grey-level bins.
struct MiFrame {
  std::vector<Eigen::Vector3f> points;
  std::vector<uint8_t> intensity_bin;
  cv::Mat grey_bin;  // CV_8UC1
  Intrinsics camera;
  // mi_edge_weight > 0: the frame, its laser edges in view at the start and their edges score there.
  const CalibrationFrame* frame = nullptr;
  std::vector<int> edges_used;
  double edges_start = 1;
};

MiFrame PrepareMiFrame(const CalibrationFrame& f, const Eigen::Matrix4d& initial,
                       const ExtrinsicCalibrationOptions& o) {
  if (f.intensity_points.empty())
    throw InputError(f.name, "the laser scan has no intensity channel (method: mi needs it)");
  MiFrame m;
  m.camera = f.camera;
  if (o.mi_edge_weight > 0) {
    m.frame = &f;
    m.edges_used = InView(f, initial, o.min_depth_m);
    m.edges_start = std::max(1e-3, FrameScore(f, m.edges_used, initial, 3 * o.scales_px.front(), o.min_depth_m));
  }
  const int bins = o.mi_bins;
  f.grey.convertTo(m.grey_bin, CV_8U, bins / 256.0, 0);  // rounds; clamp the top bin below
  m.grey_bin = cv::min(m.grey_bin, bins - 1);
  // A point may enter the view when a rotation by the whole search range (all axes) and the translation range
  // bring it in: a margin of that angle in pixels around the image.
  const double reach = (std::sqrt(3.0) * o.mi_range_deg + 1) * kDeg;
  const double margin = std::max(f.camera.fx, f.camera.fy) * std::tan(std::min(reach, 1.2));
  const Eigen::Matrix3f R = initial.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = initial.topRightCorner<3, 1>().cast<float>();
  std::vector<float> values;
  for (size_t i = 0; i < f.intensity_points.size(); ++i) {
    const Eigen::Vector3f& p = f.intensity_points[i];
    if (p.norm() > o.mi_max_range_m) continue;
    const Eigen::Vector3f q = R * p + t;
    if (q.z() < o.min_depth_m) continue;
    const double u = f.camera.fx * q.x() / q.z() + f.camera.cx, v = f.camera.fy * q.y() / q.z() + f.camera.cy;
    if (u < -margin || v < -margin || u > f.camera.width + margin || v > f.camera.height + margin) continue;
    m.points.push_back(p);
    values.push_back(f.intensity[i]);
  }
  std::vector<float> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const double n = static_cast<double>(sorted.size());
  for (float x : values) {
    const double lo = static_cast<double>(std::lower_bound(sorted.begin(), sorted.end(), x) - sorted.begin());
    const double hi = static_cast<double>(std::upper_bound(sorted.begin(), sorted.end(), x) - sorted.begin());
    m.intensity_bin.push_back(static_cast<uint8_t>(std::min<double>(bins - 1, std::floor(0.5 * (lo + hi) / n * bins))));
  }
  return m;
}

double Entropy(const double* p, int n, int stride) {
  double h = 0;
  for (int i = 0; i < n; ++i) {
    const double x = p[i * stride];
    if (x > 0) h -= x * std::log(x);
  }
  return h;
}

double MiScore(const MiFrame& m, const Eigen::Matrix4d& T, const ExtrinsicCalibrationOptions& o) {
  const int bins = o.mi_bins;
  cv::Mat H = cv::Mat::zeros(bins, bins, CV_64F);
  const Eigen::Matrix3f R = T.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = T.topRightCorner<3, 1>().cast<float>();
  const float fx = static_cast<float>(m.camera.fx), fy = static_cast<float>(m.camera.fy);
  const float cx = static_cast<float>(m.camera.cx), cy = static_cast<float>(m.camera.cy);
  const float min_z = static_cast<float>(o.min_depth_m);
  const int w = m.grey_bin.cols, h = m.grey_bin.rows;
  // Occlusion (mi_occlusion_cell_px > 0): the laser sees past foreground objects where the camera, from
  // elsewhere, does not; a point more than max(0.5 m, 10 %) behind the nearest point of its image cell is hidden.
  const int cell = static_cast<int>(std::lround(o.mi_occlusion_cell_px));
  const int gw = cell > 0 ? w / cell + 1 : 0;
  std::vector<float> zmin(cell > 0 ? static_cast<size_t>(gw) * (h / cell + 1) : 0, 1e30f);
  struct Hit {
    float z;
    int cell;
    uint8_t intensity_bin, grey_bin;
  };
  std::vector<Hit> hits;
  hits.reserve(m.points.size());
  for (size_t i = 0; i < m.points.size(); ++i) {
    const Eigen::Vector3f q = R * m.points[i] + t;
    if (q.z() < min_z) continue;
    const int u = static_cast<int>(std::lround(fx * q.x() / q.z() + cx));
    const int v = static_cast<int>(std::lround(fy * q.y() / q.z() + cy));
    if (u < 0 || v < 0 || u >= w || v >= h) continue;
    const int c = cell > 0 ? (v / cell) * gw + u / cell : 0;
    if (cell > 0) zmin[c] = std::min(zmin[c], q.z());
    hits.push_back({q.z(), c, m.intensity_bin[i], m.grey_bin.at<uint8_t>(v, u)});
  }
  int n = 0;
  for (const Hit& k : hits) {
    if (cell > 0) {
      const float z0 = zmin[static_cast<size_t>(k.cell)];
      if (k.z > z0 + std::max(0.5f, 0.1f * z0)) continue;
    }
    H.at<double>(k.intensity_bin, k.grey_bin) += 1;
    ++n;
  }
  if (n < 50) return 0;
  // Miller-Madow: the plug-in estimate exceeds the true MI by about (occupied joint - occupied marginal cells + 1)
  // / 2n, which grows as points leave the view and would reward transforms that push them out.
  double bias = 0;
  if (o.mi_bias_correction) {
    int kxy = 0, kx = 0, ky = 0;
    for (int a = 0; a < bins; ++a) {
      bool row = false, col = false;
      for (int b = 0; b < bins; ++b) {
        kxy += H.at<double>(a, b) > 0;
        row |= H.at<double>(a, b) > 0;
        col |= H.at<double>(b, a) > 0;
      }
      kx += row;
      ky += col;
    }
    bias = (kxy - kx - ky + 1) / (2.0 * n);
  }
  if (o.mi_smoothing_bins > 0) cv::GaussianBlur(H, H, cv::Size(0, 0), o.mi_smoothing_bins);
  H /= cv::sum(H)[0];
  std::vector<double> pi(bins, 0), pg(bins, 0);
  for (int a = 0; a < bins; ++a)
    for (int b = 0; b < bins; ++b) {
      pi[a] += H.at<double>(a, b);
      pg[b] += H.at<double>(a, b);
    }
  const double mi =
      Entropy(pi.data(), bins, 1) + Entropy(pg.data(), bins, 1) - Entropy(H.ptr<double>(), bins * bins, 1) - bias;
  if (!m.frame) return mi;
  // Combined with edges' score relative to the start: scale-free, so neither term needs a unit weight.
  const double e = FrameScore(*m.frame, m.edges_used, T, 3 * o.scales_px.front(), o.min_depth_m);
  return mi * std::pow(m.edges_start / std::max(1e-3, e), o.mi_edge_weight);
}

// Best transform of a grid about `centre`: rotations (angle-axis in the camera frame, about the laser origin) or
// translations, m steps each way per axis. Strict improvement only: on ties the first grid point in loop order
// wins (deterministic). *border: the best lies on the grid's outer layer.
Eigen::Matrix4d MiGrid(const std::vector<MiFrame>& frames, const Eigen::Matrix4d& centre, bool rotation, double step,
                       int m, const ExtrinsicCalibrationOptions& o, double* best_score, bool* border = nullptr) {
  const auto score = [&](const Eigen::Matrix4d& T) {
    double s = 0;
    for (const MiFrame& f : frames) s += MiScore(f, T, o);
    return s;
  };
  double best = score(centre);
  Eigen::Matrix4d best_T = centre;
  int best_k = 0;
  for (int a = -m; a <= m; ++a)
    for (int b = -m; b <= m; ++b)
      for (int c = -m; c <= m; ++c) {
        if (a == 0 && b == 0 && c == 0) continue;
        Eigen::Matrix4d T = centre;
        if (rotation) {
          const double aa[3] = {a * step * kDeg, b * step * kDeg, c * step * kDeg};
          const double t[3] = {centre(0, 3), centre(1, 3), centre(2, 3)};
          T = Compose(centre, aa, t);
        } else {
          T.topRightCorner<3, 1>() += step * Eigen::Vector3d(a, b, c);
        }
        const double s = score(T);
        if (s > best + 1e-12) {
          best = s;
          best_T = T;
          best_k = std::max({std::abs(a), std::abs(b), std::abs(c)});
        }
      }
  *best_score = best;
  if (border) *border = m > 0 && best_k == m;
  return best_T;
}

// The whole mi search from `start` (coarse: the full rotation grid; else only the refinements around start).
Eigen::Matrix4d MiSearch(const std::vector<MiFrame>& frames, const Eigen::Matrix4d& start, bool coarse,
                         const ExtrinsicCalibrationOptions& o, double* score, bool* border) {
  Eigen::Matrix4d T = start;
  *border = false;
  const auto refine_rotation = [&](double step) {
    for (int k = 0; k < o.mi_refinements; ++k) {
      step /= 4;
      T = MiGrid(frames, T, true, step, 4, o, score);
    }
  };
  if (coarse && o.mi_range_deg > 0) {
    const int n = static_cast<int>(std::floor(o.mi_range_deg / o.mi_step_deg + 1e-9));
    T = MiGrid(frames, T, true, o.mi_step_deg, n, o, score, border);
  }
  refine_rotation(o.mi_step_deg);
  if (o.mi_translation_range_m > 0) {
    const int n = static_cast<int>(std::floor(o.mi_translation_range_m / o.mi_translation_step_m + 1e-9));
    T = MiGrid(frames, T, false, coarse ? o.mi_translation_step_m : o.mi_translation_step_m / 4, coarse ? n : 4, o,
               score);
    if (coarse) T = MiGrid(frames, T, false, o.mi_translation_step_m / 4, 4, o, score);
    refine_rotation(o.mi_step_deg);
  }
  return T;
}

}  // namespace

double EdgeAlignmentScore(const CalibrationFrame& f, const Eigen::Matrix4d& T_points, const Eigen::Matrix4d& T,
                          const ExtrinsicCalibrationOptions& o) {
  return FrameScore(f, InView(f, T_points, o.min_depth_m), T, 3 * o.scales_px.front(), o.min_depth_m);
}

double MutualInformationScore(const CalibrationFrame& f, const Eigen::Matrix4d& T,
                              const ExtrinsicCalibrationOptions& o) {
  return MiScore(PrepareMiFrame(f, T, o), T, o);
}

CalibrationResult CalibrateMutualInformation(const std::vector<CalibrationFrame>& frames,
                                             const Eigen::Matrix4d& initial, const ExtrinsicCalibrationOptions& o) {
  o.Check();
  CalibrationResult res;
  res.method = "mi";
  res.initial = initial;
  res.camera_from_lidar = initial;
  std::vector<MiFrame> mf;
  for (const CalibrationFrame& f : frames) mf.push_back(PrepareMiFrame(f, initial, o));
  double start_score = 0;
  for (const MiFrame& m : mf) start_score += MiScore(m, initial, o);
  double score = start_score;
  bool border = false;
  const Eigen::Matrix4d T = MiSearch(mf, initial, true, o, &score, &border);
  res.camera_from_lidar = T;
  int in_view = 0;
  for (const MiFrame& m : mf)
    for (const Eigen::Vector3f& p : m.points) {
      const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * p.cast<double>() + T.topRightCorner<3, 1>();
      if (q.z() < o.min_depth_m) continue;
      const Eigen::Vector2d uv = m.camera.Project(q);
      in_view += uv.x() >= 0 && uv.y() >= 0 && uv.x() < m.camera.width && uv.y() < m.camera.height;
    }
  res.residuals = in_view;
  if (score <= 0) {
    res.status = "too few laser points with intensity in view";
    res.warnings.push_back(res.status);
    res.camera_from_lidar = initial;
    return res;
  }
  res.converged = true;
  res.status = fmt::format(
      "ok: mutual information {:.4f} nats at the estimate, {:.4f} at the start (sum over {} "
      "frames); no standard deviations (not a likelihood)",
      score, start_score, frames.size());
  if (border)
    res.warnings.push_back(
        "the mutual information peaks at the edge of the rotation grid (mi_range_deg): the start "
        "may be farther off than the search reaches");
  const double fine = o.scales_px.back();
  for (size_t i = 0; i < frames.size(); ++i) {
    CalibrationFrameResult fr;
    FillFrameResiduals(frames[i], initial, T, fine, o, &fr);
    if (frames.size() > 1) {
      double si = 0;
      bool bi = false;
      const Eigen::Matrix4d Ti = MiSearch({mf[i]}, T, false, o, &si, &bi);
      fr.alone_rotation_deg = RotationErrorDeg(Ti, T);
      fr.alone_translation_m = TranslationErrorM(Ti, T);
    }
    AddMatches(frames[i], T, o, fine, &fr);
    res.frames.push_back(std::move(fr));
  }
  return res;
}

cv::Mat DrawProjection(const CalibrationFrame& f, const Eigen::Matrix4d& T) {
  cv::Mat out;
  cv::cvtColor(f.grey, out, cv::COLOR_GRAY2BGR);
  out *= 0.6;
  for (size_t i = 0; i < f.laser_points.size(); ++i) {
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * f.laser_points[i] + T.topRightCorner<3, 1>();
    if (q.z() < 0.1) continue;
    const Eigen::Vector2d uv = f.camera.Project(q);
    if (!f.camera.InImage(uv.x(), uv.y())) continue;
    // Range on a log scale, 1 m red .. 80 m blue.
    const double s =
        std::clamp(std::log(std::max(1.0, static_cast<double>(f.laser_range[i]))) / std::log(80.0), 0.0, 1.0);
    cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(static_cast<int>(120 * s), 255, 255)), bgr;
    cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
    const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
    cv::circle(out, cv::Point(static_cast<int>(std::lround(uv.x())), static_cast<int>(std::lround(uv.y()))),
               std::max(1, f.camera.width / 900), cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
  }
  return out;
}

cv::Mat DrawMatches(const CalibrationFrame& f, const CalibrationFrameResult& r) {
  cv::Mat out;
  cv::cvtColor(f.grey, out, cv::COLOR_GRAY2BGR);
  out *= 0.5;
  out.setTo(cv::Scalar(160, 160, 160), f.edges);
  for (const auto& [a, b] : r.matches) {
    const cv::Point pa(static_cast<int>(std::lround(a.x())), static_cast<int>(std::lround(a.y())));
    const cv::Point pb(static_cast<int>(std::lround(b.x())), static_cast<int>(std::lround(b.y())));
    cv::line(out, pa, pb, cv::Scalar(0, 255, 255), 1);
    cv::circle(out, pa, 2, cv::Scalar(0, 255, 0), cv::FILLED);
    cv::circle(out, pb, 1, cv::Scalar(0, 0, 255), cv::FILLED);
  }
  return out;
}

}  // namespace recon

namespace recon {

cv::Mat DrawEdgeAlignment(const CalibrationFrame& f, const Eigen::Matrix4d& T, double focal_scale) {
  cv::Mat out;
  cv::cvtColor(f.grey, out, cv::COLOR_GRAY2BGR);
  out *= 0.4;
  out.setTo(cv::Scalar(150, 150, 150), f.edges);
  const Intrinsics K = ScaledCamera(f.camera, focal_scale);
  for (const LaserEdgePoint& e : f.laser_edges) {
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * e.point + T.topRightCorner<3, 1>();
    if (q.z() < 0.1) continue;
    const Eigen::Vector2d uv = K.Project(q);
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    if (u < 0 || v < 0 || u >= out.cols || v >= out.rows) continue;
    out.at<cv::Vec3b>(v, u) = cv::Vec3b(0, 255, 0);
  }
  return out;
}

}  // namespace recon
