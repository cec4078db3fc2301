// Ground-truth quality of a pair (filter_correspondences' quality.csv): EvaluatePairQuality on a
// synthetic pair through the default filter chain agrees with the pair's own inlier flags; counts
// per reject reason add up; points without depth are left out; totals give precision and recall.
// Also the pair chain options' keys (matching., filters.).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/curvature.h"
#include "pipeline/correspondence/pair_matcher.h"
#include "pipeline/correspondence/pair_quality.h"
#include "tests/support/synthetic_pair.h"

namespace recon {
namespace {

// The pair's exact points: source from the scene, target through the true motion (inliers) or
// 0.3 m off it (wrong matches), so truth is the inlier flag.
struct ExactPair {
  SyntheticPair pair;
  std::vector<Eigen::Vector3d> points_s, points_t;
};

ExactPair MakeExactPair(uint64_t seed) {
  ExactPair e;
  e.pair = MakeSyntheticPair(SyntheticPairOptions{}, seed);
  const SyntheticPair& p = e.pair;
  for (size_t k = 0; k < p.matches.size(); ++k) {
    e.points_s.push_back(p.true_points_s[k]);
    e.points_t.push_back(p.target_from_source * p.true_points_s[k] +
                         (p.inlier[k] ? Eigen::Vector3d::Zero() : Eigen::Vector3d(0.3, 0, 0)));
  }
  return e;
}

TEST(CorrespondenceQuality, DefaultChainOnSyntheticPairAgreesWithTheInlierFlags) {
  const ExactPair e = MakeExactPair(5);
  const SyntheticPair& p = e.pair;
  FrameKeypoints s, t;
  s.pixels = p.pixels_s, t.pixels = p.pixels_t;
  s.image_width = t.image_width = p.intrinsics.width;
  s.points = LiftKeypoints(p.depth_s, p.intrinsics, s.pixels);
  t.points = LiftKeypoints(p.depth_t, p.intrinsics, t.pixels);
  const FilterChainOptions chain;
  s.curvatures = ComputeKeypointCurvatures(p.depth_s, p.intrinsics, s.pixels, chain.curvature);
  t.curvatures = ComputeKeypointCurvatures(p.depth_t, p.intrinsics, t.pixels, chain.curvature);
  const FilterChainResult r = ApplyFilterChain(chain, p.matches, s, t, 11);
  ASSERT_EQ(r.status, PairStatus::kOk);

  const PairQuality q = EvaluatePairQuality(e.points_s, e.points_t, p.matches, r.reasons, p.target_from_source, 0.02);
  ASSERT_TRUE(q.evaluated);
  int finite = 0, inliers = 0, kept_true = 0, kept_false = 0, angle_false = 0;
  for (size_t k = 0; k < p.matches.size(); ++k) {
    ASSERT_TRUE(e.points_s[k].allFinite());
    ++finite;
    inliers += p.inlier[k];
    if (r.reasons[k] == RejectReason::kKept) (p.inlier[k] ? kept_true : kept_false)++;
    angle_false += r.reasons[k] == RejectReason::kAngle && !p.inlier[k];
  }
  EXPECT_EQ(q.with_depth, finite);
  EXPECT_EQ(q.true_inliers, inliers);
  EXPECT_EQ(q.kept_true, kept_true);
  EXPECT_EQ(q.kept_false, kept_false);
  EXPECT_EQ(q.rejected_false[static_cast<int>(RejectReason::kAngle)], angle_false);
  EXPECT_GT(angle_false, 100);  // the angle filter removes most wrong matches
  int rejected_true = 0;
  for (int k = 0; k < kNumRejectReasons; ++k) rejected_true += q.rejected_true[k];
  EXPECT_EQ(q.kept_true + rejected_true, q.true_inliers);
  EXPECT_EQ(q.rejected_true[static_cast<int>(RejectReason::kKept)], 0);

  QualityTotals tot;
  tot.Add(q);
  tot.Add(q);
  EXPECT_EQ(tot.pairs, 2);
  EXPECT_EQ(tot.true_inliers, 2 * inliers);
  EXPECT_DOUBLE_EQ(tot.Precision(), double(kept_true) / (kept_true + kept_false));
  EXPECT_DOUBLE_EQ(tot.Recall(), double(kept_true) / inliers);
  EXPECT_GT(tot.Precision(), 0.95);
}

TEST(CorrespondenceQuality, MatchesWithoutDepthAndTheDistanceGate) {
  const Rigid3d T;  // identity motion
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Eigen::Vector3d> ps = {{0, 0, 1}, {0, 0, 2}, {nan, nan, nan}, {1, 0, 1}};
  const std::vector<Eigen::Vector3d> pt = {{0.01, 0, 1}, {0, 0.05, 2}, {0, 0, 1}, {1, 0, 1}};
  const std::vector<Match> m = {{0, 0, 0.f}, {1, 1, 0.f}, {2, 2, 0.f}, {3, 3, 0.f}};
  const std::vector<RejectReason> why = {RejectReason::kKept, RejectReason::kKept, RejectReason::kKept,
                                         RejectReason::kDistance};
  const PairQuality q = EvaluatePairQuality(ps, pt, m, why, T, 0.02);
  EXPECT_EQ(q.with_depth, 3);    // match 2 has no source depth
  EXPECT_EQ(q.true_inliers, 2);  // 1 cm and 0 cm within 2 cm; 5 cm is not
  EXPECT_EQ(q.kept_true, 1);
  EXPECT_EQ(q.kept_false, 1);
  EXPECT_EQ(q.rejected_true[static_cast<int>(RejectReason::kDistance)], 1);
  QualityTotals none;
  EXPECT_EQ(none.Precision(), 0.0);
  EXPECT_EQ(none.Recall(), 0.0);
}

TEST(CorrespondenceQuality, PairChainCheckNamesTheSection) {
  auto key_of = [](const PairChainOptions& o) -> std::string {
    try {
      o.Check();
    } catch (const ConfigError& e) {
      return e.key();
    }
    return "";
  };
  PairChainOptions o;
  EXPECT_EQ(key_of(o), "");
  o.matching.ratio = 0;
  EXPECT_EQ(key_of(o), "matching.ratio");
  o = PairChainOptions{}, o.filters.ransac.p_good = 1.0;
  EXPECT_EQ(key_of(o), "filters.ransac.p_good");
  o = PairChainOptions{}, o.filters.angle.threshold_deg = 200;  // beyond the field table: Check()'s own bound
  EXPECT_EQ(key_of(o), "filters.angle.threshold_deg");
  o = PairChainOptions{}, o.filters.lift.min_depth_m = 2, o.filters.lift.max_depth_m = 1;  // cross-field
  EXPECT_EQ(key_of(o), "filters.lift.max_depth_m");
}

}  // namespace
}  // namespace recon
