// Capture-time compensation (registration/capture_timing.h) against exact geometry: a camera
// turning in front of a slanted plane, its depth image rendered analytically at the delayed pose
// (and row times, for a rolling shutter), keypoints from projecting known world points.
#include "pipeline/registration/capture_timing.h"

#include <gtest/gtest.h>

#include <random>

namespace recon {
namespace {

// World: the plane z = 2 + 0.5 x (metres); the frame's camera at the origin looking down +z.
// Ray from the camera `world_from_cam` through pixel (u, v) hits the plane at this depth (camera z).
double DepthOnPlane(const Rigid3d& world_from_cam, const Intrinsics& k, double u, double v) {
  const Eigen::Vector3d d = world_from_cam.R() * k.Backproject(u, v, 1.0);  // per unit camera depth
  const Eigen::Vector3d o = world_from_cam.translation;
  // o.z + t d.z = 2 + 0.5 (o.x + t d.x)
  const double t = (2.0 + 0.5 * o.x() - o.z()) / (d.z() - 0.5 * d.x());
  return t;
}

CameraTwist Turning() {
  CameraTwist tw;
  tw.w_radps = Eigen::Vector3d(0.3, 1.0, -0.2);  // about 60 deg/s
  tw.v_mps = Eigen::Vector3d(0.2, 0.0, 0.1);
  return tw;
}

// Depth image whose row r was taken at delay + readout * (r - cy) / height after the frame time.
cv::Mat RenderDepth(const Intrinsics& k, const CameraTwist& tw, double delay_s, double readout_s) {
  cv::Mat depth(k.height, k.width, CV_32FC1);
  for (int r = 0; r < k.height; ++r) {
    const Rigid3d cam = MotionOver(tw, delay_s + readout_s * (r - k.cy) / k.height);
    for (int c = 0; c < k.width; ++c) depth.at<float>(r, c) = float(DepthOnPlane(cam, k, c, r));
  }
  return depth;
}

// Keypoints of world points seen by a colour camera whose row y is exposed at readout * (y - cy) / h.
FeatureSet Keypoints(const std::vector<Eigen::Vector3d>& world, const Intrinsics& k, const CameraTwist& tw,
                     double readout_s) {
  FeatureSet f;
  for (const Eigen::Vector3d& P : world) {
    Eigen::Vector2d uv = k.Project(P);
    for (int it = 0; it < 20; ++it)
      uv = k.Project(MotionOver(tw, readout_s * (uv.y() - k.cy) / k.height).Inverse() * P);
    Keypoint kp;
    kp.x = float(uv.x());
    kp.y = float(uv.y());
    f.keypoints.push_back(kp);
  }
  return f;
}

std::vector<Eigen::Vector3d> WorldPoints(int n) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(80, 560), v(80, 400);
  const Intrinsics k;
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    const double uu = u(rng), vv = v(rng);
    pts.push_back(k.Backproject(uu, vv, DepthOnPlane(Rigid3d(), k, uu, vv)));
  }
  return pts;
}

double MeanError(const FeatureSet& f, const std::vector<Eigen::Vector3d>& truth) {
  double e = 0;
  int n = 0;
  for (size_t i = 0; i < truth.size(); ++i)
    if (f.HasDepth(i)) e += (f.points_cam[i].cast<double>() - truth[i]).norm(), ++n;
  return n ? e / n : 1e9;
}

TEST(CaptureTiming, DepthDelayIsUndone) {
  const Intrinsics k;
  const auto truth = WorldPoints(200);
  const double delay = 0.015;
  const cv::Mat depth = RenderDepth(k, Turning(), delay, 0);
  FeatureSet f = Keypoints(truth, k, Turning(), 0);
  AttachDepth(depth, k, 0, &f);  // as cache_features does: depth at the colour pixel
  const double before = MeanError(f, truth);
  const int n = ResampleAtCaptureTime(depth, k, DepthWindowLookup(0), Turning(), {delay, 0, 0}, &f);
  EXPECT_GT(n, 190);
  const double after = MeanError(f, truth);
  EXPECT_GT(before, 5e-3) << "the delay must matter for the test to mean anything";
  EXPECT_LT(after, 0.1 * before) << "before " << before << " m, after " << after << " m";
  EXPECT_LT(after, 1.5e-3);  // nearest-pixel depth lookup on a 0.5-slope plane
}

TEST(CaptureTiming, RollingShutterIsUndone) {
  const Intrinsics k;
  const auto truth = WorldPoints(200);
  const double delay = -0.01, colour_readout = 0.03, depth_readout = 0.02;
  const cv::Mat depth = RenderDepth(k, Turning(), delay, depth_readout);
  FeatureSet f = Keypoints(truth, k, Turning(), colour_readout);
  AttachDepth(depth, k, 0, &f);
  const double before = MeanError(f, truth);
  ResampleAtCaptureTime(depth, k, DepthWindowLookup(0), Turning(), {delay, colour_readout, depth_readout}, &f);
  const double after = MeanError(f, truth);
  EXPECT_LT(after, 0.1 * before) << "before " << before << " m, after " << after << " m";
  // Keypoints moved to where a global shutter at the frame time sees the points.
  double px = 0;
  for (size_t i = 0; i < truth.size(); ++i)
    if (f.HasDepth(i))
      px = std::max(px, (k.Project(truth[i]) - Eigen::Vector2d(f.keypoints[i].x, f.keypoints[i].y)).norm());
  EXPECT_LT(px, 0.05);
}

TEST(CaptureTiming, NoDelayNoReadoutChangesNothing) {
  const Intrinsics k;
  const auto truth = WorldPoints(50);
  const cv::Mat depth = RenderDepth(k, Turning(), 0, 0);
  FeatureSet f = Keypoints(truth, k, Turning(), 0);
  AttachDepth(depth, k, 1, &f);
  const FeatureSet before = f;
  ResampleAtCaptureTime(depth, k, DepthWindowLookup(1), Turning(), {0, 0, 0}, &f);
  for (size_t i = 0; i < f.size(); ++i) EXPECT_NEAR(f.depth_m[i], before.depth_m[i], 1e-6);
}

TEST(CaptureTiming, TwistsFromAConstantMotion) {
  // world_from_cam(t) = Exp(t xi): every twist estimate is xi; a bridged link is not used.
  const CameraTwist tw = Turning();
  std::vector<double> t;
  std::vector<Rigid3d> poses;
  Rigid3d p;
  for (int i = 0; i < 6; ++i) {
    t.push_back(i / 30.0);
    poses.push_back(p);
    p = p * MotionOver(tw, 1 / 30.0);
  }
  const auto tws = TwistsFromTrajectory(t, poses, {true, true, false, true, true});
  ASSERT_EQ(tws.size(), 6u);
  for (const auto& x : tws) {
    ASSERT_TRUE(x.has_value());
    EXPECT_LT((x->w_radps - tw.w_radps).norm(), 1e-3 * tw.w_radps.norm());
    EXPECT_LT((x->v_mps - tw.v_mps).norm(), 0.05 * tw.v_mps.norm());  // first-order translation
  }
  const auto isolated = TwistsFromTrajectory({0, 1, 2}, {Rigid3d(), Rigid3d(), Rigid3d()}, {false, false});
  EXPECT_FALSE(isolated[1].has_value());
}

}  // namespace
}  // namespace recon
