// The maximum-likelihood fit under the RGB-D noise model (registration/anisotropic_fit.h), on
// synthetic correspondences drawn from that model with a known motion.
#include "pipeline/registration/anisotropic_fit.h"

#include <gtest/gtest.h>

#include <random>

#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/registration/pair_alignment.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

Rigid3d KnownMotion() {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(4.0 * kDeg, Eigen::Vector3d(0.2, -1.0, 0.4).normalized()));
  return Rigid3d(q, Eigen::Vector3d(0.03, -0.02, 0.05));
}

// A point seen by the camera: pixel and depth perturbed by the model's noise, then back-projected.
Eigen::Vector3d Observe(const Eigen::Vector3d& X, const Intrinsics& k, const PointNoiseModel& m, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Vector2d uv = k.Project(X);
  const double sz = std::max(m.depth_sigma_min_m, m.depth_sigma_coeff_per_m * X.z() * X.z());
  return k.Backproject(uv.x() + m.pixel_sigma_px * g(rng), uv.y() + m.pixel_sigma_px * g(rng), X.z() + sz * g(rng));
}

// Source points inside the image, 0.8-4 m deep, with their noisy observations in both frames.
void MakeCorrespondences(size_t n, const PointNoiseModel& m, const Rigid3d& truth, std::mt19937_64& rng,
                         std::vector<Eigen::Vector3d>* src, std::vector<Eigen::Vector3d>* dst) {
  const Intrinsics k;
  std::uniform_real_distribution<double> u(40, 600), v(40, 440), z(0.8, 4.0);
  src->clear();
  dst->clear();
  while (src->size() < n) {
    const Eigen::Vector3d X = k.Backproject(u(rng), v(rng), z(rng));
    const Eigen::Vector3d Y = truth * X;
    if (Y.z() < 0.3) continue;
    src->push_back(Observe(X, k, m, rng));
    dst->push_back(Observe(Y, k, m, rng));
  }
}

double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).AngleRad() / kDeg; }

TEST(AnisotropicFit, NoiseFreeIsExact) {
  std::mt19937_64 rng(3);
  PointNoiseModel none;
  none.pixel_sigma_px = 1e-12;
  none.depth_sigma_coeff_per_m = 0;
  none.depth_sigma_min_m = 1e-12;
  std::vector<Eigen::Vector3d> src, dst;
  MakeCorrespondences(200, none, KnownMotion(), rng, &src, &dst);
  AnisotropicFitOptions o;  // the default model as weights: exact data are still fitted exactly
  const auto r = FitRigidAnisotropic(src, dst, Intrinsics(), Rigid3d(), o);
  ASSERT_TRUE(r.ok);
  EXPECT_LT(RotErrDeg(r.target_from_source, KnownMotion()), 1e-6);
  EXPECT_LT((r.target_from_source.translation - KnownMotion().translation).norm(), 1e-8);
  EXPECT_LT(r.chi2, 1e-12);
}

TEST(AnisotropicFit, BeatsTheUnweightedFitUnderDepthNoise) {
  // Kinect-like data: 1 px keypoints, depth noise 5e-3 z^2 (2 cm at 2 m). Over 40 trials the
  // likelihood fit's mean error is well below the closed-form SVD's.
  PointNoiseModel m;
  m.depth_sigma_coeff_per_m = 5e-3;
  AnisotropicFitOptions o;
  o.noise = m;
  std::mt19937_64 rng(11);
  double svd_rot = 0, ml_rot = 0, svd_t = 0, ml_t = 0;
  const int trials = 40;
  for (int t = 0; t < trials; ++t) {
    std::vector<Eigen::Vector3d> src, dst;
    MakeCorrespondences(150, m, KnownMotion(), rng, &src, &dst);
    const RigidFitResult svd = FitRigid(src, dst);
    ASSERT_TRUE(svd.ok());
    const auto ml = FitRigidAnisotropic(src, dst, Intrinsics(), svd.target_from_source, o);
    ASSERT_TRUE(ml.ok);
    svd_rot += RotErrDeg(svd.target_from_source, KnownMotion()) / trials;
    ml_rot += RotErrDeg(ml.target_from_source, KnownMotion()) / trials;
    svd_t += (svd.target_from_source.translation - KnownMotion().translation).norm() / trials;
    ml_t += (ml.target_from_source.translation - KnownMotion().translation).norm() / trials;
  }
  EXPECT_LT(ml_rot, 0.6 * svd_rot) << "svd " << svd_rot << " deg, ml " << ml_rot << " deg";
  EXPECT_LT(ml_t, 0.6 * svd_t) << "svd " << svd_t << " m, ml " << ml_t << " m";
}

TEST(AnisotropicFit, InformationIsTheInverseCovarianceOfTheEstimate) {
  // The Hessian predicts the spread of the estimate: over many trials the mean Mahalanobis norm
  // of the error (6 degrees of freedom) is about 6.
  PointNoiseModel m;
  m.depth_sigma_coeff_per_m = 5e-3;
  AnisotropicFitOptions o;
  o.noise = m;
  o.huber_scale = 0;
  std::mt19937_64 rng(5);
  double mean_chi2 = 0;
  const int trials = 60;
  for (int t = 0; t < trials; ++t) {
    std::vector<Eigen::Vector3d> src, dst;
    MakeCorrespondences(120, m, KnownMotion(), rng, &src, &dst);
    const auto r = FitRigidAnisotropic(src, dst, Intrinsics(), KnownMotion(), o);
    ASSERT_TRUE(r.ok);
    EXPECT_LT((r.information - r.information.transpose()).norm(), 1e-6 * r.information.norm());
    // Error as the left perturbation D = estimate * truth^-1 (translation first).
    const Rigid3d D = r.target_from_source * KnownMotion().Inverse();
    Eigen::Matrix<double, 6, 1> e;
    const Eigen::AngleAxisd aa(D.rotation);
    e << D.translation, aa.angle() * aa.axis();
    mean_chi2 += e.dot(r.information * e) / trials;
  }
  EXPECT_GT(mean_chi2, 4.0);
  EXPECT_LT(mean_chi2, 8.5);
}

TEST(AnisotropicFit, TooFewPointsOrMaskedOut) {
  const std::vector<Eigen::Vector3d> two = {{0, 0, 1}, {1, 0, 2}};
  EXPECT_FALSE(FitRigidAnisotropic(two, two, Intrinsics(), Rigid3d(), {}).ok);
  const std::vector<Eigen::Vector3d> four = {{0, 0, 1}, {1, 0, 2}, {0, 1, 2}, {1, 1, 3}};
  EXPECT_TRUE(FitRigidAnisotropic(four, four, Intrinsics(), Rigid3d(), {}).ok);
  EXPECT_FALSE(FitRigidAnisotropic(four, four, Intrinsics(), Rigid3d(), {}, {1, 1, 0, 0}).ok);
}

TEST(PointNoiseModel, CovarianceIsLongAlongTheRay) {
  PointNoiseModel m;
  m.depth_sigma_coeff_per_m = 1e-2;
  const Intrinsics k;
  const Eigen::Vector3d X(0, 0, 2.0);  // on the optical axis
  const Eigen::Matrix3d C = m.Covariance(X, k);
  EXPECT_NEAR(std::sqrt(C(2, 2)), 0.04, 1e-12);        // 1e-2 * 2^2
  EXPECT_NEAR(std::sqrt(C(0, 0)), 2.0 / k.fx, 1e-12);  // 1 px at 2 m
  EXPECT_THROW(PointNoiseModel{0.0}.Check(), ConfigError);
  try {
    PointNoiseModel{1.0, -1.0}.Check("sessions.s.sensor_noise.");
    ADD_FAILURE() << "negative coefficient accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "sessions.s.sensor_noise.depth_sigma_coeff_per_m");
  }
}

// align_pairs' readmission gate (pair_alignment.h ConsistentWithMotion) under the same noise
// model: correspondences drawn from it pass a 3-sigma gate at about the chi-square(3) rate
// (97.1 %), ones displaced by 3 cm (several sigma for these depths) do not, the 3-D cap applies on
// its own, and a wrong motion (1 degree off) rejects most.
TEST(ConsistentWithMotion, GatesByTheNoiseModel) {
  std::mt19937_64 rng(11);
  PointNoiseModel m;
  m.depth_sigma_coeff_per_m = 2e-3;
  std::vector<Eigen::Vector3d> src, dst;
  MakeCorrespondences(2000, m, KnownMotion(), rng, &src, &dst);
  const Intrinsics k;
  ReadmitOptions o;  // 3 sigma; the 5 cm cap would cut the far points' tails (sigma_z 3.2 cm at 4 m)
  o.max_residual_m = 1.0;
  auto share = [](const std::vector<char>& ok) {
    double n = 0;
    for (char c : ok) n += c;
    return n / ok.size();
  };
  const double inliers = share(ConsistentWithMotion(src, dst, KnownMotion(), k, m, o));
  EXPECT_GT(inliers, 0.95);
  EXPECT_LT(inliers, 0.99);
  // Displaced along the viewing ray of a near point (z < 1.5 m: sigma_z < 5 mm, 3 cm is > 6 sigma).
  std::vector<Eigen::Vector3d> near_src, near_dst;
  for (size_t i = 0; i < src.size(); ++i)
    if (dst[i].z() < 1.5) {
      near_src.push_back(src[i]);
      near_dst.push_back(dst[i] + 0.03 * dst[i].normalized());
    }
  ASSERT_GT(near_src.size(), 100u);
  EXPECT_EQ(share(ConsistentWithMotion(near_src, near_dst, KnownMotion(), k, m, o)), 0.0);
  ReadmitOptions tight = o;
  tight.max_residual_m = 1e-4;  // the cap alone: almost nothing is within 0.1 mm
  EXPECT_LT(share(ConsistentWithMotion(src, dst, KnownMotion(), k, m, tight)), 0.01);
  ReadmitOptions capped = o;
  capped.max_residual_m = 0.05;  // the default cap removes part of the far points' tails
  EXPECT_LT(share(ConsistentWithMotion(src, dst, KnownMotion(), k, m, capped)), inliers);
  const Rigid3d off(Eigen::AngleAxisd(1.0 * kDeg, Eigen::Vector3d::UnitY()) * KnownMotion().rotation,
                    KnownMotion().translation);
  EXPECT_LT(share(ConsistentWithMotion(src, dst, off, k, m, o)), 0.5);
}

}  // namespace
}  // namespace recon
