#include "pipeline/registration/information.h"

#include "pipeline/core/rigid_fit.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <random>

namespace recon {
namespace {

Rigid3d Motion() {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, -1).normalized())),
                 Eigen::Vector3d(0.4, -0.2, 1.1));
}

std::vector<Eigen::Vector3d> RandomPoints(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Vector3d> p(n);
  for (auto& v : p) v = {u(rng), u(rng), 2 + u(rng)};
  return p;
}

void ExpectSymmetricPsd(const Matrix6d& H) {
  EXPECT_LT((H - H.transpose()).cwiseAbs().maxCoeff(), 1e-9 * H.cwiseAbs().maxCoeff());
  Eigen::SelfAdjointEigenSolver<Matrix6d> es(H);
  EXPECT_GT(es.eigenvalues().minCoeff(), -1e-9 * es.eigenvalues().maxCoeff());
}

TEST(Information, PointToPointSymmetricPsdWithExpectedRank) {
  const Rigid3d T = Motion();
  const auto pts = RandomPoints(50, 1);
  const Matrix6d H = PointToPointInformation(pts, T, 0.01);
  ExpectSymmetricPsd(H);
  EXPECT_EQ(InformationRank(H), 6);
  // Translation block is N / sigma^2 * I.
  const Eigen::Matrix3d expected_tt = 50 / 1e-4 * Eigen::Matrix3d::Identity();
  EXPECT_TRUE((H.topLeftCorner<3, 3>().isApprox(expected_tt, 1e-12)));
  // Collinear points leave the rotation about the line free: rank 5.
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 20; ++i) line.push_back(Eigen::Vector3d(0.1, 0.2, 1.5) + 0.05 * i * Eigen::Vector3d(1, 1, 0.5));
  EXPECT_EQ(InformationRank(PointToPointInformation(line, T, 0.01)), 5);
  // A single point (repeated) fixes only the translation of that point: rank 3.
  std::vector<Eigen::Vector3d> one(5, Eigen::Vector3d(0.3, -0.2, 2.0));
  EXPECT_EQ(InformationRank(PointToPointInformation(one, T, 0.01)), 3);
  // Mask: only the masked points count.
  std::vector<uint8_t> mask(50, 0);
  mask[3] = mask[10] = mask[20] = 1;
  const std::vector<Eigen::Vector3d> three = {pts[3], pts[10], pts[20]};
  EXPECT_TRUE(PointToPointInformation(pts, T, 0.01, mask).isApprox(PointToPointInformation(three, T, 0.01), 1e-12));
}

TEST(Information, MatchesNumericalJacobianOfTheDocumentedPerturbation) {
  // J^T J from finite differences of r_i(x) = Exp(theta) (R p_i + t) + rho - q_i, x = (rho, theta):
  // the left perturbation T' = (Exp(theta), rho) * T of information.h.
  const Rigid3d T = Motion();
  const auto pts = RandomPoints(10, 2);
  Matrix6d H = Matrix6d::Zero();
  const double h = 1e-6;
  for (const auto& p : pts) {
    Eigen::Matrix<double, 3, 6> J;
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 6, 1> x = Eigen::Matrix<double, 6, 1>::Zero();
      x(k) = h;
      auto r = [&](const Eigen::Matrix<double, 6, 1>& d) {
        const Eigen::Vector3d w = d.tail<3>();
        const Eigen::Matrix3d dR =
            w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
        return Eigen::Vector3d(dR * (T.R() * p + T.translation) + d.head<3>());
      };
      J.col(k) = (r(x) - r(-x)) / (2 * h);
    }
    H += J.transpose() * J;
  }
  const Matrix6d analytic = PointToPointInformation(pts, T, 1.0);
  EXPECT_LT((H - analytic).cwiseAbs().maxCoeff(), 1e-6 * analytic.cwiseAbs().maxCoeff());
}

TEST(Information, InverseIsTheCovarianceOfTheFitInThePoseGraphResidual) {
  // Monte Carlo: fit T from correspondences with isotropic noise sigma, express each estimate Z
  // as optim/pose_graph.h's residual r = (delta.translation, 2 vec(delta.rotation)) with
  // delta = Z * T^-1; the sample covariance of r must be information^-1. (T has a large
  // translation, so a convention mismatch in the rotation-translation coupling shows.)
  const Rigid3d T = Motion();
  const auto src = RandomPoints(30, 7);
  const double sigma = 0.01;
  std::mt19937_64 rng(8);
  std::normal_distribution<double> noise(0, sigma);
  const int trials = 4000;
  std::vector<Eigen::Matrix<double, 6, 1>> rs;
  Eigen::Matrix<double, 6, 1> mean = Eigen::Matrix<double, 6, 1>::Zero();
  for (int k = 0; k < trials; ++k) {
    std::vector<Eigen::Vector3d> tgt;
    for (const auto& p : src) tgt.push_back(T * p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    const RigidFitResult fit = FitRigid(src, tgt);
    ASSERT_TRUE(fit.ok());
    const Rigid3d delta = fit.target_from_source * T.Inverse();
    Eigen::Quaterniond q = delta.rotation;
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    Eigen::Matrix<double, 6, 1> r;
    r << delta.translation, 2.0 * q.vec();
    rs.push_back(r);
    mean += r / trials;
  }
  Matrix6d C = Matrix6d::Zero();
  for (const auto& r : rs) C += (r - mean) * (r - mean).transpose() / (trials - 1);
  const Matrix6d expected = PointToPointInformation(src, T, sigma).inverse();
  EXPECT_LT((C - expected).norm() / expected.norm(), 0.08) << "sample\n" << C << "\nexpected\n" << expected;
  // The information of the fit is the inverse of that covariance, block by block too.
  const Eigen::Matrix3d ctt = C.topLeftCorner<3, 3>(), ett = expected.topLeftCorner<3, 3>();
  EXPECT_LT((ctt - ett).norm() / ett.norm(), 0.08);
}

TEST(Information, PointToPlaneRankFollowsTheNormals) {
  const Rigid3d T = Motion();
  const auto pts = RandomPoints(200, 3);
  // Three planes with independent normals: rank 6.
  std::vector<Eigen::Vector3d> nrm(pts.size());
  for (size_t i = 0; i < pts.size(); ++i)
    nrm[i] = i % 3 == 0 ? Eigen::Vector3d::UnitX() : i % 3 == 1 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
  const Matrix6d H = PointToPlaneInformation(pts, nrm, T, 0.01);
  ExpectSymmetricPsd(H);
  EXPECT_EQ(InformationRank(H), 6);
  // One plane: only the normal translation and the two tilts are observed: rank 3.
  std::vector<Eigen::Vector3d> plane_pts;
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.1, 1).normalized();
  const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d q = 2.0 * n + u(rng) * a + u(rng) * b;  // target point on the plane n.x = 2
    plane_pts.push_back(T.Inverse() * q);                         // its source point
  }
  const Matrix6d Hp = PointToPlaneInformation(plane_pts, std::vector<Eigen::Vector3d>(100, n), T, 0.01);
  ExpectSymmetricPsd(Hp);
  EXPECT_EQ(InformationRank(Hp), 3);
  // Its null space contains the in-plane translations and the rotation about the normal through
  // the origin combined with a compensating translation; check the plain in-plane translation.
  Eigen::Matrix<double, 6, 1> slide = Eigen::Matrix<double, 6, 1>::Zero();
  slide.head<3>() = a;
  EXPECT_LT(slide.dot(Hp * slide), 1e-9 * Hp.norm());
}

TEST(Information, InverseMatchesSwappedCorrespondences) {
  const Rigid3d T = Motion();
  const auto src = RandomPoints(40, 5);
  std::vector<Eigen::Vector3d> tgt;
  for (const auto& p : src) tgt.push_back(T * p);
  const Matrix6d H = PointToPointInformation(src, T, 0.02);
  const Matrix6d Hinv_direct = PointToPointInformation(tgt, T.Inverse(), 0.02);
  const Matrix6d Hinv = InformationOfInverse(H, T);
  EXPECT_LT((Hinv - Hinv_direct).cwiseAbs().maxCoeff(), 1e-8 * Hinv_direct.cwiseAbs().maxCoeff());
  // And back.
  EXPECT_LT((InformationOfInverse(Hinv, T.Inverse()) - H).cwiseAbs().maxCoeff(), 1e-8 * H.cwiseAbs().maxCoeff());
}

TEST(Information, FitnessAndInlierRmse) {
  const Rigid3d T = Motion();
  const auto src = RandomPoints(10, 6);
  std::vector<Eigen::Vector3d> tgt;
  for (size_t i = 0; i < src.size(); ++i) {
    tgt.push_back(T * src[i]);
    if (i < 6) tgt.back() += Eigen::Vector3d(0.003, 0, 0.004);  // 5 mm off: inlier at 1 cm
    if (i >= 8) tgt.back() += Eigen::Vector3d(0.5, 0, 0);       // outliers
  }
  const AlignmentQuality q = EvaluateCorrespondences(src, tgt, T, 0.01);
  EXPECT_EQ(q.num_correspondences, 10);
  EXPECT_EQ(q.num_inliers, 8);
  EXPECT_DOUBLE_EQ(q.fitness, 0.8);
  EXPECT_NEAR(q.inlier_rmse_m, std::sqrt(6 * 25e-6 / 8), 1e-12);
  EXPECT_EQ(EvaluateCorrespondences({}, {}, T, 0.01).fitness, 0.0);
}

}  // namespace
}  // namespace recon
