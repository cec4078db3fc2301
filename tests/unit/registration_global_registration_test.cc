#include "pipeline/registration/global_registration.h"

#include <gtest/gtest.h>

#include <random>

#include "pipeline/core/error.h"
#include "pipeline/sources/laser_scan.h"
#include "tests/support/feature_points.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

double TransErrM(const Rigid3d& a, const Rigid3d& b) { return (a.translation - b.translation).norm(); }
double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).AngleRad() / kDeg; }

// Two independently subsampled and noised ~300-point images of the same scene; the second is
// moved by b_from_a.
struct SparsePair {
  RegistrationCloud a, b;
};
SparsePair MakePair(const Rigid3d& b_from_a, uint64_t seed) {
  const testing::SparseViewPair v = testing::SparseFeatureViews(seed);
  return {RegistrationCloud{v.a, {}}, TransformCloud(RegistrationCloud{v.b, {}}, b_from_a)};
}

GlobalRegistrationOptions SparseOptions() {
  GlobalRegistrationOptions o;
  o.normal_radius_m = 0.3;
  o.feature_radius_m = 0.6;
  o.inlier_distance_m = 0.05;
  o.icp.method = IcpMethod::kPointToPoint;
  o.icp.max_correspondence_distance_m = 0.05;
  return o;
}

Rigid3d Motion(double angle_deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * kDeg, axis.normalized())), t);
}

TEST(GlobalRegistration, SparseFeatureSetsRecover28And134DegreesWithoutInitialGuess) {
  for (const auto& [angle, seed] : {std::pair<double, uint64_t>{28.0, 3}, {134.0, 4}}) {
    const Rigid3d truth = Motion(angle, Eigen::Vector3d(0.2, -0.3, 1.0), Eigen::Vector3d(0.4, -0.3, 0.1));
    const SparsePair p = MakePair(truth, seed);
    ASSERT_GE(p.a.size(), 250u);
    ASSERT_GE(p.b.size(), 250u);
    const GlobalRegistrationResult r = RegisterGlobal(p.a, p.b, SparseOptions());
    EXPECT_TRUE(r.success) << angle << " deg: " << r.status;
    EXPECT_LT(RotErrDeg(r.target_from_source, truth), 0.5) << angle << " deg";
    EXPECT_LT(TransErrM(r.target_from_source, truth), 0.01) << angle << " deg";
    EXPECT_GT(r.num_inliers, 8);
    // Plain ICP from the identity cannot: the motion is far outside its basin.
    IcpOptions icp = SparseOptions().icp;
    icp.max_correspondence_distance_m = 0.3;
    const IcpResult plain = RefineIcp(p.a, p.b, Rigid3d(), icp);
    EXPECT_GT(RotErrDeg(plain.target_from_source, truth), 5.0) << angle << " deg";
  }
}

TEST(GlobalRegistration, DeterministicForASeed) {
  const Rigid3d truth = Motion(60.0, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.2, 0.1, 0));
  const SparsePair p = MakePair(truth, 5);
  const GlobalRegistrationResult r1 = RegisterGlobal(p.a, p.b, SparseOptions());
  const GlobalRegistrationResult r2 = RegisterGlobal(p.a, p.b, SparseOptions());
  EXPECT_EQ(r1.ransac_iterations, r2.ransac_iterations);
  EXPECT_EQ(r1.num_inliers, r2.num_inliers);
  EXPECT_EQ(r1.target_from_source.ToMatrix(), r2.target_from_source.ToMatrix());
}

TEST(GlobalRegistration, UnrelatedCloudsAreNotReportedAsSuccess) {
  const SparsePair p = MakePair(Rigid3d(), 6);
  const SparsePair q = MakePair(Rigid3d(), 7);  // another scene
  GlobalRegistrationOptions o = SparseOptions();
  o.min_fitness = 0.5;
  const GlobalRegistrationResult r = RegisterGlobal(p.a, q.b, o);
  EXPECT_FALSE(r.success) << r.status << " fitness " << r.icp.fitness;
  // Too few points: a status, not a crash.
  RegistrationCloud tiny;
  tiny.points = {{0, 0, 1}, {1, 0, 1}};
  EXPECT_EQ(RegisterGlobal(tiny, tiny, o).status, "too_few_points");
}

TEST(GlobalRegistration, KittiScanAgainstItsCopyTurned150DegreesAboutTheVertical) {
  // No consecutive real scans: the scan against an independently subsampled, noised and moved copy
  // of itself (the motion is the truth), from no initial guess.
  RECON_REQUIRE_DATASET(dir, "kitti_object_velodyne_camera");
  const LaserScan scan = ReadKittiBin(dir + "/velodyne/000000.bin");
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> n(0, 0.01);
  RegistrationCloud a, b;
  for (size_t i = 0; i < scan.size(); ++i) {
    const Eigen::Vector3d p = scan.points[i].cast<double>() + Eigen::Vector3d(n(rng), n(rng), n(rng));
    (u(rng) < 0.5 ? a : b).points.push_back(p);
  }
  const Rigid3d truth = Motion(150.0, Eigen::Vector3d(0.02, 0, 1), Eigen::Vector3d(1.0, 0.3, 0.05));
  a = VoxelDownsample(a, 0.2);
  b = TransformCloud(VoxelDownsample(b, 0.2), truth);
  GlobalRegistrationOptions o;
  o.voxel_size_m = 0.5;
  o.normal_radius_m = 1.0;
  o.feature_radius_m = 2.5;
  o.normal_viewpoint = NormalViewpoint::kOrigin;
  o.mutual_filter = true;
  o.inlier_distance_m = 0.5;
  o.icp.max_correspondence_distance_m = 0.3;
  o.icp.max_iterations = 50;
  const GlobalRegistrationResult r = RegisterGlobal(a, b, o);
  EXPECT_TRUE(r.success) << r.status;
  EXPECT_LT(TransErrM(r.target_from_source, truth), 0.03);
  EXPECT_LT(RotErrDeg(r.target_from_source, truth), 0.3);
}

TEST(GlobalRegistration, CheckNamesKeys) {
  GlobalRegistrationOptions o;
  o.feature_radius_m = o.normal_radius_m;
  try {
    o.Check();
    FAIL() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("global_registration.feature_radius_m"), std::string::npos) << e.what();
  }
  o = GlobalRegistrationOptions();
  o.icp.max_iterations = 0;
  EXPECT_THROW(o.Check(), ConfigError);
}

}  // namespace
}  // namespace recon
