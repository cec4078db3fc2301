#include "pipeline/registration/iterative_fit.h"

#include <gtest/gtest.h>

#include <random>

#include "pipeline/core/error.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

Rigid3d KnownMotion() {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(7.0 * kDeg, Eigen::Vector3d(0.3, -1.0, 0.2).normalized()));
  return Rigid3d(q, Eigen::Vector3d(0.12, -0.05, 0.31));
}

// Points spread like features in a Kinect frame: x, y in [-1.5, 1.5], z in [0.8, 4] m.
std::vector<Eigen::Vector3d> ScenePoints(size_t n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> xy(-1.5, 1.5), z(0.8, 4.0);
  std::vector<Eigen::Vector3d> p(n);
  for (auto& v : p) v = {xy(rng), xy(rng), z(rng)};
  return p;
}

double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a.Inverse() * b).AngleRad() / kDeg; }
double TransErrM(const Rigid3d& a, const Rigid3d& b) { return (a.translation - b.translation).norm(); }

TEST(IterativeFit, RecoversNoiseFreeTransformExactly) {
  std::mt19937_64 rng(1);
  const auto src = ScenePoints(300, rng);
  const Rigid3d truth = KnownMotion();
  std::vector<Eigen::Vector3d> tgt;
  for (const auto& p : src) tgt.push_back(truth * p);
  const auto r = FitRigidIterative(src, tgt);
  ASSERT_EQ(r.status, IterativeFitStatus::kConverged) << ToString(r.status);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_EQ(r.num_inliers, 300);
  EXPECT_LT(RotErrDeg(r.target_from_source, truth), 0.01);
  EXPECT_LT(TransErrM(r.target_from_source, truth), 1e-4);
  EXPECT_LT(r.mse_m2, 1e-20);
}

TEST(IterativeFit, NoisyWithinBounds) {
  std::mt19937_64 rng(2);
  const auto src = ScenePoints(300, rng);
  const Rigid3d truth = KnownMotion();
  std::normal_distribution<double> noise(0, 0.005);  // 5 mm per axis
  std::vector<Eigen::Vector3d> tgt;
  for (const auto& p : src) tgt.push_back(truth * p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  const auto r = FitRigidIterative(src, tgt);
  ASSERT_EQ(r.status, IterativeFitStatus::kConverged) << ToString(r.status);
  // Expected translation error ~ sigma / sqrt(N) * sqrt(3) ~ 0.5 mm, rotation ~ sigma / (sqrt(N) * spread) ~ 0.01 deg.
  EXPECT_LT(TransErrM(r.target_from_source, truth), 0.003);
  EXPECT_LT(RotErrDeg(r.target_from_source, truth), 0.1);
  // MSE of 3-D Gaussian noise with sigma 5 mm is 3 * 25e-6 = 7.5e-5 m^2.
  EXPECT_NEAR(r.mse_m2, 7.5e-5, 2e-5);
  EXPECT_GT(r.num_inliers, 280);
}

TEST(IterativeFit, DropsInjectedOutliers) {
  for (OutlierRejection rule : {OutlierRejection::kSigma, OutlierRejection::kFraction}) {
    std::mt19937_64 rng(3);
    const auto src = ScenePoints(300, rng);
    const Rigid3d truth = KnownMotion();
    std::normal_distribution<double> noise(0, 0.003);
    std::uniform_real_distribution<double> wrong(-1.0, 1.0);
    std::vector<Eigen::Vector3d> tgt;
    std::vector<bool> is_outlier(src.size(), false);
    for (size_t i = 0; i < src.size(); ++i) {
      tgt.push_back(truth * src[i] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
      if (i % 5 == 0) {  // 20 % gross outliers, 0.3 .. 1.7 m off
        Eigen::Vector3d d(wrong(rng), wrong(rng), wrong(rng));
        tgt.back() += (0.3 + 1.4 * std::abs(wrong(rng))) * d.normalized();
        is_outlier[i] = true;
      }
    }
    IterativeFitOptions opt;
    opt.rejection = rule;
    opt.max_mse_m2 = 1e-4;  // 1 cm RMS
    const auto r = FitRigidIterative(src, tgt, opt);
    ASSERT_EQ(r.status, IterativeFitStatus::kConverged) << ToString(rule) << ": " << ToString(r.status);
    EXPECT_GT(r.iterations, 1);
    int kept_outliers = 0, kept_inliers = 0;
    for (size_t i = 0; i < src.size(); ++i) {
      if (!r.inlier_mask[i]) continue;
      (is_outlier[i] ? kept_outliers : kept_inliers)++;
    }
    EXPECT_EQ(kept_outliers, 0) << ToString(rule);
    EXPECT_GE(kept_inliers, rule == OutlierRejection::kSigma ? 230 : 150) << ToString(rule);
    EXPECT_EQ(kept_inliers, r.num_inliers);
    EXPECT_LT(TransErrM(r.target_from_source, truth), 0.003) << ToString(rule);
    EXPECT_LT(RotErrDeg(r.target_from_source, truth), 0.1) << ToString(rule);
    EXPECT_LE(r.mse_m2, opt.max_mse_m2);
  }
}

TEST(IterativeFit, DegenerateInputsGiveReasonCodes) {
  IterativeFitOptions opt;
  opt.min_inliers = 3;
  // Fewer than 3 points.
  std::vector<Eigen::Vector3d> two = {{0, 0, 1}, {1, 0, 1}};
  auto r = FitRigidIterative(two, two, opt);
  EXPECT_EQ(r.status, IterativeFitStatus::kTooFewPoints);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(r.inlier_mask.size(), 2u);
  // Below min_inliers (default 6).
  std::vector<Eigen::Vector3d> five = {{0, 0, 1}, {1, 0, 1}, {0, 1, 2}, {1, 1, 3}, {2, 0, 1}};
  EXPECT_EQ(FitRigidIterative(five, five).status, IterativeFitStatus::kTooFewPoints);
  // Collinear.
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 10; ++i) line.push_back(Eigen::Vector3d(0.1, 0.2, 1.0) + i * Eigen::Vector3d(0.3, -0.1, 0.2));
  r = FitRigidIterative(line, line, opt);
  EXPECT_EQ(r.status, IterativeFitStatus::kDegenerate);
  EXPECT_EQ(r.iterations, 1);
  // All equal.
  std::vector<Eigen::Vector3d> same(10, Eigen::Vector3d(0.5, 0.5, 2.0));
  EXPECT_EQ(FitRigidIterative(same, same, opt).status, IterativeFitStatus::kDegenerate);
  // Empty input.
  EXPECT_EQ(FitRigidIterative({}, {}, opt).status, IterativeFitStatus::kTooFewPoints);
}

TEST(IterativeFit, NoiseAboveThresholdIsNotConverged) {
  std::mt19937_64 rng(4);
  const auto src = ScenePoints(200, rng);
  std::normal_distribution<double> noise(0, 0.02);  // 2 cm per axis: MSE ~ 1.2e-3 m^2 > 1e-4
  std::vector<Eigen::Vector3d> tgt;
  for (const auto& p : src) tgt.push_back(p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  IterativeFitOptions opt;
  opt.max_mse_m2 = 1e-4;
  opt.max_iterations = 5;
  const auto r = FitRigidIterative(src, tgt, opt);
  EXPECT_EQ(r.status, IterativeFitStatus::kNotConverged);
  EXPECT_LE(r.iterations, 5);
  EXPECT_GT(r.mse_m2, 1e-4);
  // Dropping stops at min_inlier_fraction rather than fitting a handful of points.
  opt.rejection = OutlierRejection::kFraction;
  opt.drop_fraction = 0.5;
  opt.max_iterations = 20;
  opt.min_inlier_fraction = 0.3;
  const auto f = FitRigidIterative(src, tgt, opt);
  EXPECT_EQ(f.status, IterativeFitStatus::kTooFewPoints);
  EXPECT_EQ(f.num_inliers, 60);
}

TEST(IterativeFit, LiteralEq3CriterionIsApplied) {
  std::mt19937_64 rng(5);
  const auto src = ScenePoints(100, rng);
  std::normal_distribution<double> noise(0, 0.004);
  std::vector<Eigen::Vector3d> tgt;
  for (const auto& p : src) tgt.push_back(p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  IterativeFitOptions opt;
  opt.max_iterations = 1;
  EXPECT_EQ(FitRigidIterative(src, tgt, opt).status, IterativeFitStatus::kConverged);
  opt.max_mean_residual_m = 0.001;  // mean |r| of this noise is ~6.4 mm
  const auto r = FitRigidIterative(src, tgt, opt);
  EXPECT_EQ(r.status, IterativeFitStatus::kNotConverged);
  EXPECT_NEAR(r.mean_residual_m, 0.004 * std::sqrt(8.0 / M_PI), 0.0015);
}

TEST(IterativeFit, OptionsCheckNamesKey) {
  IterativeFitOptions o;
  o.max_mse_m2 = 0;
  try {
    o.Check();
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "iterative_fit.max_mse_m2");
  }
  o = {};
  o.min_inliers = 2;
  EXPECT_THROW(o.Check(), ConfigError);
  o = {};
  o.drop_fraction = 1.0;
  EXPECT_THROW(o.Check(), ConfigError);
  ReadOptions(YAML::Load("{rejection: fraction}"), "fit", "test.yaml", &o);
  EXPECT_EQ(o.rejection, OutlierRejection::kFraction);
  EXPECT_THROW(ReadOptions(YAML::Load("{rejection: median}"), "fit", "test.yaml", &o), ConfigError);
}

}  // namespace
}  // namespace recon
