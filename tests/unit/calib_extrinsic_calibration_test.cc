// Extrinsic calibration on the synthetic rig (pipeline/calib/synthetic_rig.h): both methods recover
// a known offset from a perturbed start; a scene without horizontal edges raises the
// unconstrained-direction warning, a full scene does not.
#include "pipeline/calib/extrinsic_calibration.h"

#include <gtest/gtest.h>

#include "pipeline/calib/synthetic_rig.h"

namespace recon {
namespace {

SyntheticRigOptions RigOptions() { return VgaSyntheticRig(0.0); }
Eigen::Matrix4d TrueExtrinsic() { return SyntheticRigTruth(); }

std::vector<CalibrationFrame> Frames(const SyntheticRigOptions& rig, const ExtrinsicCalibrationOptions& o, int n) {
  LaserImageOptions laser;  // organised: the rig's scan is a rings x azimuth grid
  std::vector<CalibrationFrame> frames;
  for (int i = 0; i < n; ++i) {
    const SyntheticRigFrame f = RenderSyntheticRigFrame(rig, TrueExtrinsic(), i);
    frames.push_back(PrepareCalibrationFrame("f" + std::to_string(i), f.grey, rig.camera, f.scan, laser, o));
  }
  return frames;
}

TEST(ExtrinsicCalibration, EdgesRecoverSyntheticOffset) {
  ExtrinsicCalibrationOptions o;
  const auto frames = Frames(RigOptions(), o, 6);
  ASSERT_GT(frames[0].laser_edges.size(), 100u);
  const Eigen::Matrix4d start = PerturbExtrinsic(TrueExtrinsic(), 3, 3, 3, 0.05, -0.05, 0.03);
  const CalibrationResult r = CalibrateEdges(frames, start, o);
  ASSERT_TRUE(r.converged) << r.status;
  EXPECT_LT(RotationErrorDeg(r.camera_from_lidar, TrueExtrinsic()), 0.1);
  EXPECT_LT(TranslationErrorM(r.camera_from_lidar, TrueExtrinsic()), 0.005);
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
  std::printf("full scene: smallest constraint ratio %g\n", r.constraint_ratios[0]);
  for (double s : r.stddev) EXPECT_GT(s, 0);
  ASSERT_EQ(r.frames.size(), frames.size());
  for (const auto& f : r.frames) {
    EXPECT_LT(f.final_mean_distance_px, f.initial_mean_distance_px);
    EXPECT_LT(f.alone_rotation_deg, 0.5);
    EXPECT_FALSE(f.matches.empty());
  }
}

TEST(ExtrinsicCalibration, PaperRecoversSyntheticOffset) {
  ExtrinsicCalibrationOptions o;
  o.method = "paper";
  const auto frames = Frames(RigOptions(), o, 6);
  ASSERT_FALSE(frames[0].laser_corners.empty());
  const Eigen::Matrix4d start = PerturbExtrinsic(TrueExtrinsic(), 1, 1, 1);
  const CalibrationResult r = CalibratePaper(frames, start, o);
  ASSERT_TRUE(r.converged) << r.status;
  const double rot = RotationErrorDeg(r.camera_from_lidar, TrueExtrinsic());
  const double tr = TranslationErrorM(r.camera_from_lidar, TrueExtrinsic());
  std::printf("paper: rotation error %.3f deg, translation error %.4f m (start 1.73 deg)\n", rot, tr);
  EXPECT_LT(rot, RotationErrorDeg(start, TrueExtrinsic()));
  EXPECT_LT(rot, 0.5);
  EXPECT_LT(tr, 0.05);
}

TEST(ExtrinsicCalibration, VerticalOnlySceneWarns) {
  ExtrinsicCalibrationOptions o;
  SyntheticRigOptions rig = RigOptions();
  rig.vertical_only = true;
  const auto frames = Frames(rig, o, 3);
  const CalibrationResult r = CalibrateEdges(frames, PerturbExtrinsic(TrueExtrinsic(), 0.5, 0.5, 0.5), o);
  std::printf("vertical-only scene: constraint ratios %g %g %g %g %g %g\n", r.constraint_ratios[0],
              r.constraint_ratios[1], r.constraint_ratios[2], r.constraint_ratios[3], r.constraint_ratios[4],
              r.constraint_ratios[5]);
  bool warned = false;
  for (const auto& w : r.warnings) warned |= w.find("does not constrain") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(ExtrinsicCalibration, OptionsCheckNamesTheKey) {
  ExtrinsicCalibrationOptions o;
  o.scales_px.clear();
  try {
    o.Check("stages.calibrate_extrinsics.");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "stages.calibrate_extrinsics.scales_px");
  }
}

}  // namespace
}  // namespace recon
