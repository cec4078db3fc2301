// Sensor models: lift and project are inverse for the pinhole and the spherical / ring models,
// beams are unit and match the range image layout's pixel centres, and the angle between beams.
#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/core/sensor_model.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180;

void ExpectRoundTrip(const SensorModel& m, double u, double v, double range) {
  const Eigen::Vector3d p = m.Lift(u, v, range);
  EXPECT_NEAR(p.norm(), range, 1e-9);
  double u2 = 0, v2 = 0;
  ASSERT_TRUE(m.Project(p, &u2, &v2));
  EXPECT_NEAR(u2, u, 1e-9);
  EXPECT_NEAR(v2, v, 1e-9);
}

TEST(SensorModel, PinholeLiftProjectAndDepth) {
  Intrinsics k;
  k.width = 640, k.height = 480, k.fx = 525, k.fy = 525, k.cx = 319.5, k.cy = 239.5;
  const PinholeSensor m(k);
  ExpectRoundTrip(m, 100.25, 400.5, 2.5);
  // The principal point's beam is the optical axis; depth z vs range along the beam.
  EXPECT_LT((m.Beam(319.5, 239.5) - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
  const Eigen::Vector3d d = m.LiftDepth(0, 0, 2.0);
  EXPECT_NEAR(d.z(), 2.0, 1e-12);
  EXPECT_GT(m.Lift(0, 0, 2.0).z(), 0);
  EXPECT_LT(m.Lift(0, 0, 2.0).z(), 2.0);
  double u, v;
  EXPECT_FALSE(m.Project(Eigen::Vector3d(0, 0, -1), &u, &v));
  // Neighbouring pixels at the centre are 1/fx rad apart.
  EXPECT_NEAR(SensorModel::AngleBetween(m.Beam(319.5, 239.5), m.Beam(320.5, 239.5)), std::atan(1.0 / 525), 1e-12);
}

TEST(SensorModel, SphericalMatchesTheRangeImageLayout) {
  // 1-degree bins, elevation -30..30: pixel (u, v) = (180, 30) is the bin of azimuth (-1, 0] deg and
  // elevation [-1, 0) deg: its centre beam has azimuth -0.5 deg, elevation -0.5 deg.
  const SphericalSensor m(60, 360, -30 * kDeg, 30 * kDeg);
  const Eigen::Vector3d b = m.Beam(180, 30);
  EXPECT_NEAR(std::atan2(b.y(), b.x()) / kDeg, -0.5, 1e-9);
  EXPECT_NEAR(std::asin(b.z()) / kDeg, -0.5, 1e-9);
  EXPECT_NEAR(b.norm(), 1.0, 1e-12);
  ExpectRoundTrip(m, 12.3, 45.6, 7.0);
  ExpectRoundTrip(m, 359.2, 0.1, 3.0);  // near the +-180 deg seam
  double u, v;
  EXPECT_FALSE(m.Project(Eigen::Vector3d(1, 0, 5), &u, &v));  // 78.7 deg elevation: above the image
  // Neighbouring columns are 1 degree apart on the horizon.
  const SphericalSensor h(1, 360, -0.5 * kDeg, 0.5 * kDeg);
  EXPECT_NEAR(SensorModel::AngleBetween(h.Beam(10, 0), h.Beam(11, 0)) / kDeg, 1.0, 1e-9);
}

TEST(SensorModel, RingsUseTheirBeamTable) {
  const std::vector<double> el = {10 * kDeg, 2 * kDeg, -5 * kDeg, -25 * kDeg};  // uneven, highest first
  const SphericalSensor m(el, 1800);
  for (int r = 0; r < 4; ++r) EXPECT_NEAR(std::asin(m.Beam(0, r).z()), el[r], 1e-12);
  ExpectRoundTrip(m, 900.0, 2.0, 12.0);
  ExpectRoundTrip(m, 17.5, 2.5, 4.0);  // between beams: interpolated elevation
  double u, v;
  EXPECT_FALSE(m.Project(Eigen::Vector3d(1, 0, -1), &u, &v));  // -45 deg: below the lowest beam's half row
  EXPECT_NEAR(SensorModel::AngleBetween(m.Beam(5, 0), m.Beam(5, 1)), 8 * kDeg, 1e-9);
}

}  // namespace
}  // namespace recon
