// The report's choice of the up axis (report.h ChooseUpAxis) and the view it gives (plots.h
// AxesViewedFrom): upright cameras name the world's up axis with its sign, in a z-up world as in
// a y-down one; tilted cameras fall back to the axis of least spread; every view is right-handed.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "pipeline/eval/plots.h"
#include "pipeline/eval/report.h"

namespace recon {
namespace {

// Cameras turning about the world axis `up` (unit), camera -y along up, moving on a circle.
std::vector<StampedPose> UprightCameras(const Eigen::Matrix3d& world_from_upright, double tilt_rad = 0) {
  std::vector<StampedPose> poses;
  for (int k = 0; k < 12; ++k) {
    const double yaw = 0.4 * k;
    // In the "upright" frame z is up; a camera looking along x_h with y down: columns x, y, z of R.
    const Eigen::Vector3d look(std::cos(yaw), std::sin(yaw), 0), down(0, 0, -1);
    Eigen::Matrix3d R;
    R.col(2) = look, R.col(1) = down, R.col(0) = down.cross(look);
    R = R * Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d::UnitX()).toRotationMatrix();
    StampedPose p;
    p.timestamp_s = k;
    p.world_from_cam =
        Rigid3d(world_from_upright * R, world_from_upright * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.01 * k));
    poses.push_back(p);
  }
  return poses;
}

TEST(EvalReport, UprightCamerasNameTheUpAxisWithItsSign) {
  EXPECT_EQ(ChooseUpAxis(UprightCameras(Eigen::Matrix3d::Identity())).axis, 3);  // z up (TUM-style world)
  // A camera-style world, y down: upright z maps to world -y.
  Eigen::Matrix3d y_down;
  y_down << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  const UpAxis up = ChooseUpAxis(UprightCameras(y_down));
  EXPECT_EQ(up.axis, -2) << up.reason;
  EXPECT_EQ(AxisName(up.axis), "-y");
  EXPECT_NE(up.reason.find("-y"), std::string::npos) << up.reason;
}

TEST(EvalReport, TiltedCamerasFallBackToTheAxisOfLeastSpread) {
  // Cameras pitched 70 deg: their mean -y no longer points along one axis; positions span x and y.
  const UpAxis up = ChooseUpAxis(UprightCameras(Eigen::Matrix3d::Identity(), 70 * M_PI / 180));
  EXPECT_EQ(up.axis, 3) << up.reason;
  EXPECT_NE(up.reason.find("least"), std::string::npos) << up.reason;
}

TEST(EvalReport, EveryViewIsRightHanded) {
  for (int up : {1, -1, 2, -2, 3, -3}) {
    const auto [h, v] = AxesViewedFrom(up);
    const Eigen::Vector3d eh = Eigen::Vector3d::Unit(h), ev = Eigen::Vector3d::Unit(v);
    const Eigen::Vector3d eu = (up > 0 ? 1.0 : -1.0) * Eigen::Vector3d::Unit(std::abs(up) - 1);
    EXPECT_TRUE(eh.cross(ev).isApprox(eu)) << "up " << up;
  }
  EXPECT_THROW(AxesViewedFrom(0), ConfigError);
}

}  // namespace
}  // namespace recon
