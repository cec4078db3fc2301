// method: mi (mutual information of laser intensity and image grey level) on the synthetic rig with a
// reflectance channel: it recovers a known rotation offset from the 3-degree start (translation held); the
// reflectance leaves the rest of a render unchanged; a scan without intensity is refused; the occlusion test
// raises the MI at the truth; on KITTI 000000 (the
// one real frame where mi meets the figure from every 3-degree start, results file) the PJLab protocol
// start (+3 +3 +3 deg) ends within 0.5 deg of the reference.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "pipeline/calib/calibration_file.h"
#include "pipeline/calib/extrinsic_calibration.h"
#include "pipeline/calib/synthetic_rig.h"
#include "pipeline/core/error.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

std::vector<CalibrationFrame> Frames(const SyntheticRigOptions& rig, const ExtrinsicCalibrationOptions& o, int n) {
  std::vector<CalibrationFrame> frames;
  for (int i = 0; i < n; ++i) {
    const SyntheticRigFrame f = RenderSyntheticRigFrame(rig, SyntheticRigTruth(), i);
    frames.push_back(
        PrepareCalibrationFrame("f" + std::to_string(i), f.grey, rig.camera, f.scan, LaserImageOptions(), o));
  }
  return frames;
}

SyntheticRigOptions ReflectanceRig() {
  SyntheticRigOptions rig = VgaSyntheticRig(0.01);
  rig.reflectance = true;
  return rig;
}

TEST(MutualInformation, RecoversSyntheticRotation) {
  ExtrinsicCalibrationOptions o;
  o.method = "mi";
  const auto frames = Frames(ReflectanceRig(), o, 3);
  ASSERT_GT(frames[0].intensity_points.size(), 1000u);
  const Eigen::Matrix4d truth = SyntheticRigTruth();
  const Eigen::Matrix4d start = PerturbExtrinsic(truth, 3, -3, 3);
  const CalibrationResult r = CalibrateExtrinsics(frames, start, o);
  ASSERT_TRUE(r.converged) << r.status;
  const double rot = RotationErrorDeg(r.camera_from_lidar, truth);
  std::printf("mi, 3 frames, start %.3f deg off: %.4f deg off the truth; %s\n", RotationErrorDeg(start, truth), rot,
              r.status.c_str());
  EXPECT_LT(rot, 0.3);
  EXPECT_EQ(TranslationErrorM(r.camera_from_lidar, truth), 0);  // held
  EXPECT_GT(MutualInformationScore(frames[0], truth, o), MutualInformationScore(frames[0], start, o));
  ASSERT_EQ(r.frames.size(), frames.size());
  for (const auto& f : r.frames) EXPECT_LT(f.alone_rotation_deg, 0.5);
}

TEST(MutualInformation, OcclusionTestDropsHiddenPoints) {
  // With the wall in range, the laser (0.25 m from the camera) sees wall beside the boards' edges where the
  // camera sees the board: those pairs only blur the histogram at the truth, and the occlusion test drops them.
  ExtrinsicCalibrationOptions o;
  o.method = "mi";
  o.mi_max_range_m = 40;
  const auto frames = Frames(ReflectanceRig(), o, 1);
  const double plain = MutualInformationScore(frames[0], SyntheticRigTruth(), o);
  o.mi_occlusion_cell_px = 8;
  const double occluded = MutualInformationScore(frames[0], SyntheticRigTruth(), o);
  std::printf("synthetic frame 0 at the truth: MI %.4f nats, with the occlusion test %.4f\n", plain, occluded);
  EXPECT_GT(occluded, plain);
}

TEST(MutualInformation, KittiFrameFromTheProtocolStart) {
  RECON_REQUIRE_DATASET(dir, "kitti_object_velodyne_camera");
  ExtrinsicCalibrationOptions o;
  o.method = "mi";
  const RigCalibration c = ReadRigCalibrationFile(dir + "/calib/000000.txt");
  LaserImageOptions rings;
  rings.layout = "rings";
  const CalibrationFrame f = PrepareCalibrationFrame("000000", cv::imread(dir + "/image_2/000000.png"), c.camera,
                                                     ReadLaserScan(dir + "/velodyne/000000.bin"), rings, o);
  ASSERT_EQ(f.intensity_points.size(), 115384u);  // README: every point of the scan, with its reflectance
  const Eigen::Matrix4d start = PerturbExtrinsic(c.camera_from_lidar, 3, 3, 3);
  const CalibrationResult r = CalibrateExtrinsics({f}, start, o);
  ASSERT_TRUE(r.converged) << r.status;
  const double rot = RotationErrorDeg(r.camera_from_lidar, c.camera_from_lidar);
  std::printf("KITTI 000000, mi from +3 +3 +3 deg: %.3f deg off the reference; %s\n", rot, r.status.c_str());
  EXPECT_LT(rot, 0.5);
}

TEST(MutualInformation, ReflectanceChangesNothingElse) {
  SyntheticRigOptions plain = VgaSyntheticRig(0.01);
  const SyntheticRigFrame a = RenderSyntheticRigFrame(plain, SyntheticRigTruth(), 2);
  const SyntheticRigFrame b = RenderSyntheticRigFrame(ReflectanceRig(), SyntheticRigTruth(), 2);
  EXPECT_TRUE(a.scan.intensity.empty());
  ASSERT_EQ(b.scan.intensity.size(), b.scan.size());
  ASSERT_EQ(a.scan.size(), b.scan.size());
  EXPECT_EQ(a.scan.valid, b.scan.valid);
  for (size_t i = 0; i < a.scan.size(); ++i) ASSERT_EQ(a.scan.points[i], b.scan.points[i]) << i;
  EXPECT_EQ(cv::norm(a.grey, b.grey, cv::NORM_INF), 0);
}

TEST(MutualInformation, ScanWithoutIntensityIsRefused) {
  ExtrinsicCalibrationOptions o;
  o.method = "mi";
  const auto frames = Frames(VgaSyntheticRig(0.01), o, 1);
  EXPECT_TRUE(frames[0].intensity_points.empty());
  try {
    CalibrateExtrinsics(frames, SyntheticRigTruth(), o);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("f0"), std::string::npos) << e.what();
  }
  o.mi_step_deg = 6;
  try {
    o.Check("stages.calibrate_extrinsics.");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "stages.calibrate_extrinsics.mi_step_deg");
  }
}

}  // namespace
}  // namespace recon
