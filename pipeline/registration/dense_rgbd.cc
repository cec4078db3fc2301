#include "pipeline/registration/dense_rgbd.h"

#include <limits>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>

namespace recon {
namespace {

// Grey image and depth with NaN for invalid pixels (OpenCV's odometry sample does so, so that the
// depth pyramids do not blend holes in).
void Prepare(const Frame& f, cv::Mat* grey, cv::Mat* depth) {
  if (f.color.channels() == 3)
    cv::cvtColor(f.color, *grey, cv::COLOR_BGR2GRAY);
  else
    *grey = f.color.clone();
  *depth = f.depth_m.clone();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  depth->forEach<float>([nan](float& d, const int*) {
    if (!(d > 0) || !std::isfinite(d)) d = nan;
  });
}

}  // namespace

DenseRgbdResult AlignDenseRgbd(const Frame& source, const Frame& target, const Rigid3d& guess) {
  DenseRgbdResult r;
  r.j_from_i = guess;
  if (source.color.empty() || target.color.empty() || source.depth_m.empty() || target.depth_m.empty() ||
      source.color.size() != target.color.size() || source.depth_m.size() != source.color.size() ||
      target.depth_m.size() != target.color.size()) {
    r.status = "missing or mismatched images";
    return r;
  }
  const Intrinsics& k = source.intrinsics;
  const cv::Mat K = (cv::Mat_<float>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  cv::Mat sg, sd, tg, td;
  Prepare(source, &sg, &sd);
  Prepare(target, &tg, &td);
  cv::Mat init(4, 4, CV_64FC1);
  const Eigen::Matrix4d g = guess.ToMatrix();
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) init.at<double>(a, b) = g(a, b);
  cv::Ptr<cv::rgbd::RgbdICPOdometry> odo = cv::rgbd::RgbdICPOdometry::create(K);
  cv::Mat Rt;
  bool ok = false;
  try {
    ok = odo->compute(sg, sd, cv::Mat(), tg, td, cv::Mat(), Rt, init);  // p_dst = Rt p_src
  } catch (const cv::Exception& e) {
    r.status = std::string("opencv: ") + e.what();
    return r;
  }
  if (!ok || Rt.rows != 4 || Rt.cols != 4) {
    r.status = "RgbdICPOdometry failed";
    return r;
  }
  Eigen::Matrix4d m;
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) m(a, b) = Rt.at<double>(a, b);
  if (!m.allFinite()) {
    r.status = "RgbdICPOdometry returned a non-finite motion";
    return r;
  }
  r.ok = true;
  r.status = "ok";
  r.j_from_i = Rigid3d::FromMatrix(m);
  return r;
}

double TruncatedAlignmentCost(const IcpResult& s, double radius_m) {
  if (s.num_source_points <= 0 || !(radius_m > 0)) return 1.0;
  const double q = s.inlier_rmse_m / radius_m;
  return s.fitness * q * q + (1.0 - s.fitness);
}

}  // namespace recon
