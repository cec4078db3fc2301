// camera.depth_registration: estimated through `recon run` (issue 19): a synthetic session rendered with a
// known colour-depth offset and colour focal length (sources/synthetic.h; the session's camera and ground
// truth are the depth camera's, as in 7-Scenes) -> calibrate_extrinsics writes colour_from_depth near the
// truth, extract_frames writes the colour camera's intrinsics and depth registered into it (checked
// against the colour camera's own rendered depth) and the reference poses of the colour camera; the later
// stages still run for the session.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>

#include "pipeline/calib/extrinsic_calibration.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/synthetic.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

TEST(DepthRegistrationStage, SyntheticUnregisteredSessionThroughRecon) {
  testing::TempDir d;
  const std::string synthetic =
      "{preset: near, trajectory: trail, num_frames: 10, step_m: 0.05, step_deg: 2.0, seed: 1, "
      "camera: {width: 640, height: 480, fx: 585, fy: 585, cx: 319.5, cy: 239.5}, "
      "colour_from_depth: [0.4, -0.3, 0.5, 0.025, -0.004, 0.006], colour_focal_px: 525}";
  const std::string job = testing::WriteSyntheticJob(d, synthetic, "", "camera: {depth_registration: estimated}");
  std::string out;
  ASSERT_EQ(testing::RunRecon("run " + job + " --until align_pairs", &out), 0) << out;
  EXPECT_NE(out.find("calibrate_extrinsics"), std::string::npos) << out;
  // The truth, from the same options.
  SyntheticOptions so;
  so.preset = "near";
  so.num_frames = 10;
  so.step_m = 0.05;
  so.step_deg = 2.0;
  so.intrinsics.fx = so.intrinsics.fy = 585;
  so.colour_from_depth = {0.4, -0.3, 0.5, 0.025, -0.004, 0.006};
  so.colour_focal_px = 525;
  const Eigen::Matrix4d truth = SyntheticColourFromDepth(so);
  const YAML::Node y = YAML::LoadFile(d / "ws/s/05_calibration/extrinsics.yaml");
  Eigen::Matrix4d est;
  for (int i = 0; i < 16; ++i) est(i / 4, i % 4) = y["colour_from_depth"][i].as<double>();
  const double rot = RotationErrorDeg(est, truth), trans = TranslationErrorM(est, truth);
  const double focal = y["colour_camera"]["fx"].as<double>();
  std::printf("through recon: colour_from_depth %.4f deg %.5f m off the truth, colour focal %.2f px (truth 525)\n", rot,
              trans, focal);
  EXPECT_LT(rot, 0.1);
  EXPECT_LT(trans, 0.005);
  EXPECT_NEAR(focal, 525, 5);
  EXPECT_TRUE(FileExists(d / "ws/s/05_calibration/edges_000000.jpg"));
  // extract_frames: the colour camera's intrinsics, and frame 0's depth near the colour camera's own.
  const YAML::Node k = YAML::LoadFile(d / "ws/s/10_frames/intrinsics.yaml");
  EXPECT_DOUBLE_EQ(k["fx"].as<double>(), focal);
  const SyntheticSession session(so);
  Intrinsics kc = so.intrinsics;
  kc.fx = kc.fy = 525;
  cv::Mat unused, own;
  session.scene().Render(Rigid3d::FromMatrix(session.trajectory()[0].ToMatrix() * truth.inverse()), kc, &unused, &own,
                         so.max_depth_m);
  const cv::Mat reg = ReadDepthExr(d / "ws/s/10_frames/depth/000000.exr");
  ASSERT_EQ(reg.size(), own.size());
  int both = 0, close = 0;
  for (int v = 0; v < own.rows; ++v)
    for (int u = 0; u < own.cols; ++u) {
      const float a = own.at<float>(v, u), b = reg.at<float>(v, u);
      if (a > 0 && b > 0) {
        ++both;
        close += std::abs(a - b) < 0.01f;
      }
    }
  std::printf("registered depth of frame 0: %d pixels, %.4f within 1 cm of the colour camera's own\n", both,
              static_cast<double>(close) / both);
  EXPECT_GT(both, 200000);
  EXPECT_GT(static_cast<double>(close) / both, 0.95);
  // The later stages ran for the session.
  EXPECT_TRUE(FileExists(d / "ws/s/40_pairwise/manifest.yaml")) << out;
}

}  // namespace
}  // namespace recon
