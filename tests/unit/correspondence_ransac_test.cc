// RANSAC (seed 004 quadruples + GOODSAC + K-means, and adaptive 3-point), the iteration count L,
// determinism, robust refit, failure on too few points, the filter wrapper and the score S.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/correspondence/ransac.h"

namespace recon {
namespace {

struct Problem {
  std::vector<Eigen::Vector3d> src, tgt;
  std::vector<bool> inlier;
  Rigid3d T;
};

// n correspondences at 0.5-3 m depth; a fraction are wrong (target replaced by a random point of
// the same volume, at least 0.3 m from the true one). Noise on the true targets: isotropic
// Gaussian sigma_m, or with kinect the Kinect v1 depth noise 0.0012 + 0.0019 (z - 0.4)^2 m along
// the target camera's ray.
Problem MakeProblem(int n, double outlier_fraction, double sigma_m, uint64_t seed, bool kinect = false) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  Problem p;
  p.T = Rigid3d(Eigen::AngleAxisd(0.35, Eigen::Vector3d(0.2, 1.0, -0.3).normalized()).toRotationMatrix(),
                Eigen::Vector3d(0.3, -0.1, 0.25));
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d s(1.2 * u(rng), 0.9 * u(rng), 1.75 + 1.25 * u(rng));
    p.src.push_back(s);
    const Eigen::Vector3d t = p.T * s;
    if (kinect) {
      const double z = t.z();
      p.tgt.push_back(t + (0.0012 + 0.0019 * (z - 0.4) * (z - 0.4)) * g(rng) * t.normalized());
    } else {
      p.tgt.push_back(t + sigma_m * Eigen::Vector3d(g(rng), g(rng), g(rng)));
    }
    p.inlier.push_back(true);
  }
  const int n_out = static_cast<int>(std::lround(outlier_fraction * n));
  for (int i = 0; i < n_out; ++i) {
    const int k = (i * 7919) % n;  // spread over the indices
    if (!p.inlier[k]) continue;
    Eigen::Vector3d w;
    do {
      w = p.T * Eigen::Vector3d(1.2 * u(rng), 0.9 * u(rng), 1.75 + 1.25 * u(rng));
    } while ((w - p.T * p.src[k]).norm() < 0.3);
    p.tgt[k] = w;
    p.inlier[k] = false;
  }
  return p;
}

double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a * b.Inverse()).AngleRad() * 180.0 / M_PI; }
double TransErrM(const Rigid3d& a, const Rigid3d& b) { return (a.translation - b.translation).norm(); }

TEST(CorrespondenceRansac, PaperIterationCountIs18) {
  // Seed 004: p_g = 0.8, p_fail = 1e-4 -> L = 17.48, rounded up to 18.
  EXPECT_EQ(PaperRansacIterations(0.8, 1e-4), 18);
  EXPECT_NEAR(std::log(1e-4) / std::log(1 - std::pow(0.8, 4)), 17.48, 0.005);
  EXPECT_EQ(PaperRansacIterations(0.5, 1e-4), 143);
  EXPECT_EQ(PaperRansacIterations(0.8, 1e-4, 3), 13);
  // And the estimator draws exactly L samples.
  const Problem p = MakeProblem(200, 0.1, 0.0, 1);
  const RansacResult r = EstimateRigidRansac(p.src, p.tgt, RansacOptions{}, 5);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.iterations, 18);
}

TEST(CorrespondenceRansac, RecoversTheTransformAtHalfOutliersNoiseFree) {
  const Problem p = MakeProblem(400, 0.5, 0.0, 2);
  RansacOptions paper;
  paper.p_good = 0.5;  // the inlier ratio assumed by L (143 quadruples)
  RansacOptions adaptive;
  adaptive.method = RansacMethod::kAdaptive;
  for (const RansacOptions& o : {paper, adaptive}) {
    for (uint64_t seed = 0; seed < 5; ++seed) {
      const RansacResult r = EstimateRigidRansac(p.src, p.tgt, o, seed);
      ASSERT_TRUE(r.ok) << ToString(o.method);
      EXPECT_LT(RotErrDeg(r.target_from_source, p.T), 0.01) << ToString(o.method) << " seed " << seed;
      EXPECT_LT(TransErrM(r.target_from_source, p.T), 1e-4) << ToString(o.method) << " seed " << seed;
      // The kept set is exactly the true inliers.
      ASSERT_EQ(r.inliers.size(), 200u);
      for (int i : r.inliers) EXPECT_TRUE(p.inlier[i]);
    }
  }
}

TEST(CorrespondenceRansac, RecoversTheTransformAt30PercentOutliersWithNoise) {
  // Kinect-like depth noise with the default depth-squared residual scale, and isotropic 5 mm
  // noise with residual_scale none.
  for (bool kinect : {true, false}) {
    const Problem p = MakeProblem(500, 0.3, 0.005, 3, kinect);
    RansacOptions paper;
    if (!kinect) paper.residual_scale = ResidualScale::kNone;
    RansacOptions adaptive = paper;
    adaptive.method = RansacMethod::kAdaptive;
    for (const RansacOptions& o : {paper, adaptive}) {
      const std::string what = std::string(ToString(o.method)) + (kinect ? " kinect" : " isotropic");
      const RansacResult r = EstimateRigidRansac(p.src, p.tgt, o, 7);
      ASSERT_TRUE(r.ok) << what;
      EXPECT_LT(RotErrDeg(r.target_from_source, p.T), 0.1) << what;
      EXPECT_LT(TransErrM(r.target_from_source, p.T), 0.002) << what;
      int tp = 0;
      for (int i : r.inliers) tp += p.inlier[i];
      EXPECT_GE(tp, 0.97 * 350) << what;
      EXPECT_GE(tp, static_cast<int>(r.inliers.size()) - 1) << what;  // at most one wrong pair kept
      EXPECT_GT(r.rmse_m, 0.001) << what;
      EXPECT_LT(r.rmse_m, 0.012) << what;
      if (o.method == RansacMethod::kPaperGoodsac) {
        EXPECT_EQ(r.candidates, 50) << what;
        EXPECT_LT(r.candidates_kept, 50) << what;  // K-means ran
        EXPECT_GT(r.candidates_kept, 0) << what;
      }
    }
  }
}

TEST(CorrespondenceRansac, DeterministicForASeed) {
  const Problem p = MakeProblem(300, 0.3, 0.01, 4);
  for (RansacMethod m : {RansacMethod::kPaperGoodsac, RansacMethod::kAdaptive}) {
    RansacOptions o;
    o.method = m;
    const RansacResult a = EstimateRigidRansac(p.src, p.tgt, o, 1234);
    const RansacResult b = EstimateRigidRansac(p.src, p.tgt, o, 1234);
    ASSERT_TRUE(a.ok);
    EXPECT_EQ(a.inliers, b.inliers);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.target_from_source.ToMatrix(), b.target_from_source.ToMatrix());  // bitwise
  }
}

TEST(CorrespondenceRansac, NearOutliersAreKeptOutOfTheFinalFit) {
  // Noise-free true pairs at 0.5-1 m plus wrong pairs displaced by only 6-12 cm: inside the
  // 0.15 m gate, so the paper refit (one fit on all gate inliers) is biased; the tight refit is not.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  Problem p = MakeProblem(300, 0.0, 0.0, 5);
  for (auto& s : p.src) s.z() = 0.5 + 0.5 * u(rng);
  for (size_t i = 0; i < p.src.size(); ++i) p.tgt[i] = p.T * p.src[i];
  for (int i = 0; i < 300; i += 10) {
    p.tgt[i] += (0.06 + 0.06 * u(rng)) * Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized();
    p.inlier[i] = false;
  }
  RansacOptions robust;
  RansacOptions paper;
  paper.refine = false;
  paper.kept_sigma_factor = 0.0;
  const RansacResult r = EstimateRigidRansac(p.src, p.tgt, robust, 9);
  const RansacResult q = EstimateRigidRansac(p.src, p.tgt, paper, 9);
  ASSERT_TRUE(r.ok && q.ok);
  EXPECT_LT(RotErrDeg(r.target_from_source, p.T), 1e-4);
  EXPECT_LT(TransErrM(r.target_from_source, p.T), 1e-6);
  EXPECT_EQ(r.inliers.size(), 270u);                      // kept set: exactly the true pairs
  EXPECT_GT(TransErrM(q.target_from_source, p.T), 1e-4);  // biased by the near outliers
  EXPECT_EQ(q.inliers.size(), 300u);                      // the 0.15 m gate keeps them all
}

TEST(CorrespondenceRansac, TooFewPointsFailWithoutCrashing) {
  const Problem p = MakeProblem(3, 0.0, 0.0, 6);
  RansacOptions o;
  EXPECT_FALSE(EstimateRigidRansac(p.src, p.tgt, o, 1).ok);  // quadruples need 4
  EXPECT_FALSE(EstimateRigidRansac({}, {}, o, 1).ok);
  o.method = RansacMethod::kAdaptive;
  EXPECT_TRUE(EstimateRigidRansac(p.src, p.tgt, o, 1).ok);  // 3 points suffice
  EXPECT_FALSE(EstimateRigidRansac({p.src[0], p.src[1]}, {p.tgt[0], p.tgt[1]}, o, 1).ok);
  // Degenerate: all points on a line.
  std::vector<Eigen::Vector3d> line, line_t;
  for (int i = 0; i < 20; ++i) {
    line.emplace_back(0.1 * i, 0, 1);
    line_t.push_back(p.T * line.back());
  }
  EXPECT_FALSE(EstimateRigidRansac(line, line_t, RansacOptions{}, 1).ok);
}

TEST(CorrespondenceRansac, FilterMarksOnlyKeptOutliers) {
  const Problem p = MakeProblem(100, 0.2, 0.0, 8);
  CorrespondenceSet s;
  s.point_s = p.src;
  s.point_t = p.tgt;
  s.pixel_s.assign(100, Eigen::Vector2f::Zero());
  s.pixel_t = s.pixel_s;
  s.curvature_s.assign(100, 0.f);
  s.curvature_t = s.curvature_s;
  s.reason.assign(100, RejectReason::kKept);
  s.reason[1] = RejectReason::kArea;  // a true pair rejected earlier stays so
  int wrong_idx = -1;
  for (int i = 0; i < 100; ++i)
    if (!p.inlier[i] && wrong_idx < 0) wrong_idx = i;
  s.reason[wrong_idx] = RejectReason::kAngle;
  RansacResult r;
  const FilterStats st = RansacFilter(RansacOptions{}, 3, &s, &r);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(st.input, 98);
  EXPECT_EQ(st.rejected, 19);
  EXPECT_EQ(s.reason[1], RejectReason::kArea);
  EXPECT_EQ(s.reason[wrong_idx], RejectReason::kAngle);
  for (int i = 0; i < 100; ++i) {
    if (i == 1 || i == wrong_idx) continue;
    EXPECT_EQ(s.reason[i], p.inlier[i] ? RejectReason::kKept : RejectReason::kRansac) << i;
  }
  // Inliers are reported as indices into the set.
  EXPECT_EQ(r.inliers.size(), 79u);
  for (int i : r.inliers) EXPECT_EQ(s.reason[i], RejectReason::kKept);
}

TEST(CorrespondenceRansac, FastMinimalFitEqualsTheSvdFit) {
  // Random 3- and 4-point samples, random rotations (up to 180 deg) and noise (so the 4-point fit
  // is a true least-squares problem): the closed-form minimal fit equals FitRigid.
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  int compared = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const int k = 3 + trial % 2;
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Rigid3d T(Eigen::AngleAxisd(M_PI * (0.5 + 0.5 * u(rng)), axis).toRotationMatrix(),
                    Eigen::Vector3d(u(rng), u(rng), u(rng)));
    const double noise = (trial % 3) * 0.01;
    std::vector<Eigen::Vector3d> s(k), t(k);
    for (int a = 0; a < k; ++a) {
      s[a] = Eigen::Vector3d(u(rng), u(rng), 2 + u(rng));
      t[a] = T * s[a] + noise * Eigen::Vector3d(g(rng), g(rng), g(rng));
    }
    const int idx[4] = {0, 1, 2, 3};
    Rigid3d fast;
    const bool ok = FitMinimalSample(s, t, idx, k, &fast);
    const RigidFitResult svd = FitRigid(s, t);
    ASSERT_EQ(ok, svd.ok()) << trial;
    if (!ok) continue;
    ++compared;
    EXPECT_LT((fast * svd.target_from_source.Inverse()).AngleRad(), 1e-9) << trial;
    EXPECT_LT((fast.translation - svd.target_from_source.translation).norm(), 1e-9) << trial;
    if (noise == 0) {
      EXPECT_LT((fast * T.Inverse()).AngleRad(), 1e-9) << trial;
    }
  }
  EXPECT_EQ(compared, 4000);
}

TEST(CorrespondenceRansac, MinimalFitRejectsCollinearSamples) {
  const std::vector<Eigen::Vector3d> s = {{0, 0, 1}, {0.1, 0, 1}, {0.3, 0, 1}, {0.7, 0, 1}};
  const int idx[4] = {0, 1, 2, 3};
  Rigid3d T;
  EXPECT_FALSE(FitMinimalSample(s, s, idx, 3, &T));
  EXPECT_FALSE(FitMinimalSample(s, s, idx, 4, &T));
}

TEST(CorrespondenceRansac, KeptResidualCapBoundsTheKeptSet) {
  const Problem p = MakeProblem(600, 0.3, 0.0, 21, /*kinect=*/true);
  RansacOptions o;
  const RansacResult loose = EstimateRigidRansac(p.src, p.tgt, o, 3);
  o.kept_max_residual_m = 0.01;
  const RansacResult capped = EstimateRigidRansac(p.src, p.tgt, o, 3);
  ASSERT_TRUE(loose.ok && capped.ok);
  EXPECT_LT(capped.inliers.size(), loose.inliers.size());
  EXPECT_GT(capped.inliers.size(), 100u);
  for (int i : capped.inliers) EXPECT_LE((capped.target_from_source * p.src[i] - p.tgt[i]).norm(), 0.01 + 1e-6) << i;
  // The cap only removes: every capped inlier is a loose one.
  for (int i : capped.inliers) EXPECT_TRUE(std::binary_search(loose.inliers.begin(), loose.inliers.end(), i)) << i;
}

TEST(CorrespondenceRansac, WeightedRefitFollowsThePreciseNearPoints) {
  // 200 near points (0.6-1 m, 1 mm noise) and 200 far ones (3-4 m) whose targets are all off by
  // 1.5 cm in x (inside every gate at that depth): the unweighted refit splits the difference,
  // the 1 / z^4-weighted one follows the near points.
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  const Rigid3d T(Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.1, 1, 0).normalized()).toRotationMatrix(),
                  Eigen::Vector3d(0.02, 0.01, -0.01));
  std::vector<Eigen::Vector3d> src, tgt;
  for (int i = 0; i < 400; ++i) {
    const bool far = i % 2;
    const double z = far ? 3.5 + 0.5 * u(rng) : 0.8 + 0.2 * u(rng);
    const Eigen::Vector3d s(0.5 * z * u(rng), 0.4 * z * u(rng), z);
    src.push_back(s);
    tgt.push_back(T * s + 0.001 * Eigen::Vector3d(g(rng), g(rng), g(rng)) +
                  (far ? Eigen::Vector3d(0.015, 0, 0) : Eigen::Vector3d::Zero()));
  }
  RansacOptions weighted, plain;
  weighted.weighted_refit = true;
  const RansacResult w = EstimateRigidRansac(src, tgt, weighted, 5);
  const RansacResult q = EstimateRigidRansac(src, tgt, plain, 5);
  ASSERT_TRUE(w.ok && q.ok);
  EXPECT_LT(TransErrM(w.target_from_source, T), 0.002);
  EXPECT_GT(TransErrM(q.target_from_source, T), 0.004);
}

TEST(CorrespondenceRansac, OptionsCheck) {
  EXPECT_NO_THROW(RansacOptions{}.Check());
  RansacOptions o;
  o.p_good = 1.0;
  try {
    o.Check();
    FAIL() << "p_good 1 accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "p_good");
  }
  o = RansacOptions{};
  o.kept_max_residual_m = -0.01;
  EXPECT_THROW(o.Check(), ConfigError);
  o = RansacOptions{};
  o.max_iterations = 5;  // below min_iterations 10
  EXPECT_THROW(o.Check(), ConfigError);
}

}  // namespace
}  // namespace recon
