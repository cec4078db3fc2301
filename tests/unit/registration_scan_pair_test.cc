#include "pipeline/registration/scan_pair.h"

#include <gtest/gtest.h>

#include <random>

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A corridor 2 m wide and 2.5 m high along x (floor, ceiling, two walls) with pillars at irregular
// places along one wall (so that the motion along the corridor is observable), sampled on a grid
// of spacing s, 2 mm noise; the points with x in [x0, x1] (world frame = a's frame).
RegistrationCloud Corridor(double x0, double x1, double s, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, 0.002);
  RegistrationCloud c;
  auto add = [&](double x, double y, double z) {
    if (x >= x0 && x <= x1) c.points.emplace_back(x + n(rng), y + n(rng), z + n(rng));
  };
  for (double x = -1; x <= 11; x += s)
    for (double t = 0; t <= 2.5; t += s) {
      add(x, -1, t);
      add(x, 1, t);
      if (t <= 2) add(x, t - 1, 0), add(x, t - 1, 2.5);
    }
  for (double px : {1.3, 2.1, 4.6, 7.2})  // 0.3 m square pillars against the wall y = 1
    for (double t = 0; t <= 2.5; t += s)
      for (double u = 0; u <= 0.3; u += s) {
        add(px + u, 0.7, t);
        add(px, 0.7 + u, t);
        add(px + 0.3, 0.7 + u, t);
      }
  return c;
}

double TransErrM(const Rigid3d& a, const Rigid3d& b) { return (a.translation - b.translation).norm(); }
double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).AngleRad() / kDeg; }

struct ScanPairTest : ::testing::Test {
  // a sees x in [-1, 9]; b, 1.6 m further along, sees only x in [2, 8] (a covers b fully, b covers
  // about 60 % of a), in b's own frame.
  const Rigid3d b_from_a{Eigen::Quaterniond(Eigen::AngleAxisd(3 * kDeg, Eigen::Vector3d::UnitZ())),
                         Eigen::Vector3d(-1.6, 0.05, 0.02)};
  const RegistrationCloud a = Corridor(-1, 9, 0.08, 1);
  const RegistrationCloud b = TransformCloud(Corridor(2, 8, 0.08, 2), b_from_a);
  // A guess off by 15 cm and 2 degrees (an odometry's error).
  const Rigid3d guess =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(2 * kDeg, Eigen::Vector3d(0.3, 0.2, 1).normalized())),
              Eigen::Vector3d(0.12, -0.08, 0.03)) *
      b_from_a;
  const std::vector<double> radii = {0.8, 0.32, 0.16, 0.08};
  IcpOptions icp = [] {
    IcpOptions o;
    o.max_iterations = 50;
    return o;
  }();
};

TEST_F(ScanPairTest, RecoversTheMotionWithTheBetterCoveredScanAsSource) {
  const ScanPairResult r = RegisterScanPair(a, b, guess, icp, radii);
  EXPECT_TRUE(r.reversed);  // b (all inside a) is the better-covered scan
  EXPECT_LT(TransErrM(r.icp.target_from_source, b_from_a), 0.005);
  EXPECT_LT(RotErrDeg(r.icp.target_from_source, b_from_a), 0.1);
  // Nearly all of b lies within one grid step of a; a's points beyond b's extent do not.
  EXPECT_GT(r.fitness_ba, 0.95);
  EXPECT_LT(r.fitness_ab, 0.75);
  EXPECT_DOUBLE_EQ(r.icp.fitness, r.fitness_ba);
}

TEST_F(ScanPairTest, TheSameResultWithTheScansSwapped) {
  const ScanPairResult ab = RegisterScanPair(a, b, guess, icp, radii);
  const ScanPairResult ba = RegisterScanPair(b, a, guess.Inverse(), icp, radii);
  EXPECT_FALSE(ba.reversed);
  EXPECT_LT(TransErrM(ba.icp.target_from_source.Inverse(), ab.icp.target_from_source), 1e-6);
  EXPECT_NEAR(ba.icp.fitness, ab.icp.fitness, 1e-9);
  EXPECT_NEAR(ba.fitness_ab, ab.fitness_ba, 1e-9);
}

TEST_F(ScanPairTest, FailsVisiblyWithoutRadii) {
  const ScanPairResult r = RegisterScanPair(a, b, guess, icp, {});
  EXPECT_EQ(r.icp.status, "failed");
  EXPECT_EQ(r.icp.fitness, 0.0);
}

}  // namespace
}  // namespace recon
