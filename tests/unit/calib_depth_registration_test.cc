// colour_from_depth of an unregistered RGB-D sensor (issue 19): a synthetic session rendered with a known
// colour-depth offset and colour focal length (sources/synthetic.h colour_from_depth, colour_focal_px,
// the Kinect's 585 px depth / 525 px colour) -> the edges method recovers the offset and the focal from the
// identity start; the depth registered into the colour camera (forward warp, z-buffer) matches the depth
// rendered by the colour camera itself; extrinsics.yaml reads back; bad files name themselves.
#include "pipeline/calib/depth_registration.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "pipeline/calib/calibration_artifacts.h"
#include "pipeline/calib/extrinsic_calibration.h"
#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/synthetic.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

constexpr double kColourFocal = 525;

SyntheticOptions Unregistered(int frames) {
  SyntheticOptions o;
  o.num_frames = frames;
  o.trajectory = "trail";
  o.step_m = 0.05;
  o.step_deg = 2.0;
  o.intrinsics.fx = o.intrinsics.fy = 585;  // the depth camera (what the source reports)
  o.colour_from_depth = {0.4, -0.3, 0.5, 0.025, -0.004, 0.006};
  o.colour_focal_px = kColourFocal;
  return o;
}

Intrinsics ColourCamera(const SyntheticOptions& o) {
  Intrinsics k = o.intrinsics;
  k.fx = k.fy = o.colour_focal_px;
  return k;
}

struct Recovery {
  double rotation_deg, translation_m, focal_px;
};

// 10 frames of the preset, start = identity with the colour camera = the depth camera.
Recovery Recover(const std::string& preset) {
  SyntheticOptions so = Unregistered(10);
  so.preset = preset;
  const SyntheticSession session(so);
  const ExtrinsicCalibrationOptions o = DepthSensorOptions(ExtrinsicCalibrationOptions{});
  EXPECT_EQ(o.focal, "estimated");
  std::vector<CalibrationFrame> frames;
  for (int i = 0; i < session.num_frames(); ++i) {
    cv::Mat colour, depth;
    session.RenderFrame(i, &colour, &depth);
    frames.push_back(
        PrepareDepthCalibrationFrame("f" + std::to_string(i), colour, so.intrinsics, depth, so.intrinsics, o));
    EXPECT_GT(frames.back().laser_edges.size(), 200u) << i;
  }
  const Eigen::Matrix4d truth = SyntheticColourFromDepth(so);
  const CalibrationResult r = CalibrateExtrinsics(frames, Eigen::Matrix4d::Identity(), o);
  EXPECT_TRUE(r.converged) << r.status;
  const Recovery got{RotationErrorDeg(r.camera_from_lidar, truth), TranslationErrorM(r.camera_from_lidar, truth),
                     so.intrinsics.fx * r.focal_scale};
  std::printf(
      "%s: start %.3f deg %.4f m, focal 585 (truth %.0f): estimate %.4f deg %.5f m off, focal %.2f px "
      "(sd %.2f), rms %.2f px\n",
      preset.c_str(), RotationErrorDeg(Eigen::Matrix4d::Identity(), truth),
      TranslationErrorM(Eigen::Matrix4d::Identity(), truth), kColourFocal, got.rotation_deg, got.translation_m,
      got.focal_px, so.intrinsics.fx * r.focal_scale_stddev, r.rms_residual_px);
  EXPECT_GT(r.focal_scale_stddev, 0);
  for (double s : r.stddev) EXPECT_GT(s, 0);
  for (const auto& f : r.frames) EXPECT_LT(f.final_mean_distance_px, f.initial_mean_distance_px) << f.name;
  return got;
}

// The synthetic target (0.1 deg, 5 mm) on the near preset (boxes 0.5-0.8 m before a wall at 0.8 m:
// depth contrast separates rotation from translation). At 1.5 m (middle) the two trade against each other
// along a shallow valley of the edge cost, and texture edges pick a point in it: a looser bound.
TEST(DepthRegistration, EdgesRecoverSyntheticColourDepthOffset) {
  const Recovery near = Recover("near");
  EXPECT_LT(near.rotation_deg, 0.1);
  EXPECT_LT(near.translation_m, 0.005);
  EXPECT_NEAR(near.focal_px, kColourFocal, 0.01 * kColourFocal);
  const Recovery middle = Recover("middle");
  EXPECT_LT(middle.rotation_deg, 0.3);
  EXPECT_LT(middle.translation_m, 0.01);
  EXPECT_NEAR(middle.focal_px, kColourFocal, 0.01 * kColourFocal);
}

TEST(DepthRegistration, ForwardWarpMatchesTheColourCamerasOwnDepth) {
  const SyntheticOptions so = Unregistered(1);
  const SyntheticSession session(so);
  cv::Mat colour, depth;
  session.RenderFrame(0, &colour, &depth);
  DepthRegistration reg;
  reg.depth_camera = so.intrinsics;
  reg.colour_camera = ColourCamera(so);
  reg.colour_from_depth = SyntheticColourFromDepth(so);
  // The depth the colour camera would see, rendered at its own pose.
  const Rigid3d world_from_colour =
      Rigid3d::FromMatrix(session.trajectory()[0].ToMatrix() * reg.colour_from_depth.inverse());
  cv::Mat unused, truth;
  session.scene().Render(world_from_colour, reg.colour_camera, &unused, &truth, so.max_depth_m);
  Rigid3d pose = session.trajectory()[0];
  cv::Mat registered = depth.clone();
  RegisterDepthFrame(reg, &registered, &pose);
  ASSERT_EQ(registered.size(), truth.size());
  EXPECT_LT((pose.ToMatrix() - world_from_colour.ToMatrix()).norm(), 1e-9);
  // Over the colour pixels whose surface point the depth camera sees in its image.
  int both = 0, truth_valid = 0, close = 0;
  const Eigen::Matrix4d depth_from_colour = reg.colour_from_depth.inverse();
  for (int v = 0; v < truth.rows; ++v)
    for (int u = 0; u < truth.cols; ++u) {
      const float t = truth.at<float>(v, u), g = registered.at<float>(v, u);
      if (!(t > 0)) continue;
      const Eigen::Vector3d p = depth_from_colour.topLeftCorner<3, 3>() * reg.colour_camera.Backproject(u, v, t) +
                                depth_from_colour.topRightCorner<3, 1>();
      const Eigen::Vector2d d = reg.depth_camera.Project(p);
      if (!reg.depth_camera.InImage(d.x(), d.y())) continue;
      ++truth_valid;
      if (t > 0 && g > 0) {
        ++both;
        if (std::abs(t - g) < 0.005f) ++close;
      }
    }
  const double coverage = static_cast<double>(both) / truth_valid, agree = static_cast<double>(close) / both;
  std::printf("registered depth: %.4f of the colour camera's depth covered, %.4f of it within 5 mm\n", coverage, agree);
  EXPECT_GT(coverage, 0.95);  // the rest: surfaces the depth camera sees occluded (2.5 cm baseline)
  EXPECT_GT(agree, 0.98);     // the rest: pixels next to a depth edge, where the nearest-pixel splat lands across it
  // The identity with the same intrinsics leaves a depth image unchanged.
  reg.colour_camera = reg.depth_camera;
  reg.colour_from_depth.setIdentity();
  const cv::Mat same = RegisterDepthToColour(depth, reg);
  EXPECT_EQ(cv::norm(same, depth, cv::NORM_INF), 0.0);
}

TEST(DepthRegistration, ExtrinsicsFileReadsBackAndBadFilesNameThemselves) {
  testing::TempDir d;
  CalibrationResult r;
  r.method = "edges";
  r.converged = true;
  r.focal_estimated = true;
  r.focal_scale = 0.9;
  r.camera_from_lidar = SyntheticColourFromDepth(Unregistered(1));
  Intrinsics depth_k;
  depth_k.fx = depth_k.fy = 585;
  CalibrationFrame f;
  f.name = "000000";
  f.camera = depth_k;
  f.grey = cv::Mat::zeros(480, 640, CV_8UC1);
  f.edges = cv::Mat::zeros(480, 640, CV_8UC1);
  WriteDepthCalibrationArtifacts(d.path(), r, {f}, depth_k);
  EXPECT_TRUE(FileExists(d / "edges_000000.jpg"));
  const DepthRegistration reg = ReadDepthRegistration(d / "extrinsics.yaml");
  EXPECT_LT((reg.colour_from_depth - r.camera_from_lidar).norm(), 1e-8);
  EXPECT_NEAR(reg.colour_camera.fx, 526.5, 1e-6);
  EXPECT_EQ(reg.depth_camera.fx, 585);
  EXPECT_EQ(reg.colour_camera.width, 640);
  // Missing, a rig's file, not converged: InputError naming the file.
  const auto names_file = [](const std::string& path) {
    try {
      ReadDepthRegistration(path);
    } catch (const InputError& e) {
      return std::string(e.what()).find(path) != std::string::npos;
    }
    return false;
  };
  EXPECT_TRUE(names_file(d / "none.yaml"));
  testing::WriteText(d / "rig.yaml", CalibrationYaml(r));
  EXPECT_TRUE(names_file(d / "rig.yaml"));
  r.converged = false;
  testing::WriteText(d / "failed.yaml", CalibrationYaml(r, &depth_k, &depth_k));
  EXPECT_TRUE(names_file(d / "failed.yaml"));
}

}  // namespace
}  // namespace recon
