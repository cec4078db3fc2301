// The DLT steps of Dahinden's method on exact hand-made correspondences.
#include "pipeline/calib/dlt.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

namespace recon {
namespace {

TEST(WeightedHomographyDlt, RecoversAnExactHomography) {
  Eigen::Matrix3d H;
  H << 1.02, 0.03, 12.0, -0.02, 0.98, -7.5, 1e-5, -2e-5, 1.0;
  std::vector<Eigen::Vector2d> src, dst;
  std::vector<double> w;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 4; ++j) {
      src.emplace_back(40.0 + 130 * i + 3 * j, 25.0 + 110 * j);
      dst.push_back(ApplyHomography(H, src.back()));
      w.push_back(0.2 + 0.1 * ((i + j) % 5));
    }
  const auto est = WeightedHomographyDlt(src, dst, w);
  ASSERT_TRUE(est.has_value());
  EXPECT_LT((*est - H).norm(), 1e-8);
}

TEST(WeightedHomographyDlt, WeightsDecideBetweenConflictingPairs) {
  // Four pairs that agree with H and one grossly wrong pair: weighting the wrong one by zero gives H exactly,
  // weighting it fully does not.
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
  H(0, 2) = 5;
  std::vector<Eigen::Vector2d> src = {{0, 0}, {100, 0}, {100, 100}, {0, 100}, {50, 50}, {20, 70}};
  std::vector<Eigen::Vector2d> dst;
  for (const auto& p : src) dst.push_back(ApplyHomography(H, p));
  dst[4] += Eigen::Vector2d(30, -20);
  const auto zero = WeightedHomographyDlt(src, dst, {1, 1, 1, 1, 0, 1});
  const auto full = WeightedHomographyDlt(src, dst, {1, 1, 1, 1, 1, 1});
  ASSERT_TRUE(zero && full);
  EXPECT_LT((*zero - H).norm(), 1e-9);
  EXPECT_GT((*full - H).norm(), 1e-3);
}

TEST(WeightedHomographyDlt, RefusesTooFewOrCollinearPoints) {
  std::vector<Eigen::Vector2d> s = {{0, 0}, {1, 0}, {2, 0}};
  EXPECT_FALSE(WeightedHomographyDlt(s, s).has_value());
  s = {{0, 0}, {1, 0}, {2, 0}, {3, 0}, {4, 0}};
  EXPECT_FALSE(WeightedHomographyDlt(s, s).has_value());
}

TEST(ProjectionMatrixDlt, RecoversPAndItsDecomposition) {
  Eigen::Matrix3d K;
  K << 700, 0.0, 610, 0, 705, 180, 0, 0, 1;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, -1).normalized()).toRotationMatrix();
  const Eigen::Vector3d C(0.3, -0.1, 0.25);
  Eigen::Matrix<double, 3, 4> P;
  P << K * R, -K * R * C;
  std::vector<Eigen::Vector3d> X;
  std::vector<Eigen::Vector2d> x;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 2; ++k) {
        // Points in front of the camera: camera-frame points mapped back to the sensor frame.
        const Eigen::Vector3d pc(-2.0 + 2 * i, -1.5 + 1.5 * j, 4.0 + 3 * k + 0.5 * i);
        X.push_back(R.transpose() * pc + C);
        x.push_back((P * X.back().homogeneous()).hnormalized());
      }
  const auto est = ProjectionMatrixDlt(X, x);
  ASSERT_TRUE(est.has_value());
  const Eigen::Matrix<double, 3, 4> Pn = P / P.block<1, 3>(2, 0).norm();
  EXPECT_LT((*est - Pn).norm() / Pn.norm(), 1e-9);
  const ProjectionDecomposition d = DecomposeProjectionMatrix(*est);
  EXPECT_LT((d.K - K).norm(), 1e-6);
  EXPECT_LT((d.camera_from_sensor_rotation - R).norm(), 1e-9);
  EXPECT_LT((d.centre - C).norm(), 1e-9);
  EXPECT_NEAR(d.camera_from_sensor_rotation.determinant(), 1.0, 1e-12);
  // A negatively scaled P decomposes to the same camera.
  const ProjectionDecomposition dn = DecomposeProjectionMatrix(-*est);
  EXPECT_LT((dn.centre - C).norm(), 1e-9);
  EXPECT_LT((dn.K - K).norm(), 1e-6);
}

TEST(ProjectionMatrixDlt, RefusesFewerThanSixPairs) {
  std::vector<Eigen::Vector3d> X = {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 2}, {2, 1, 3}};
  std::vector<Eigen::Vector2d> x(5, Eigen::Vector2d::Zero());
  EXPECT_FALSE(ProjectionMatrixDlt(X, x).has_value());
}

}  // namespace
}  // namespace recon
