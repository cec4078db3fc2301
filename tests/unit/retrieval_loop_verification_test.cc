// VerifyPair on a synthetic pair with ground truth (tests/support/synthetic_pair.h): the true
// pair is accepted with the true motion, the same descriptors on scrambled geometry are not, and
// each acceptance gate says why it rejects.
#include "pipeline/retrieval/loop_verification.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "tests/support/synthetic_pair.h"

namespace recon {
namespace {

struct Fixture {
  SyntheticPair pair;
  PreparedFrame source, target;
};

// Keypoints at the synthetic pixels with exact 3-D points (an inlier's target point is the true
// point moved by target_from_source; an outlier's is another keypoint's); descriptors: one random
// unit vector per keypoint, shared by both frames with a little noise. scramble_target: the
// target's geometry is permuted against its descriptors, so the matches are wrong.
Fixture MakeFixture(bool scramble_target, const FilterChainOptions& chain) {
  SyntheticPairOptions so;
  so.num_matches = 400;
  so.outlier_fraction = 0.2;
  Fixture f;
  f.pair = MakeSyntheticPair(so, 7);
  const SyntheticPair& p = f.pair;
  const int n = static_cast<int>(p.matches.size());
  std::mt19937_64 rng(11);
  std::normal_distribution<float> gauss(0.f, 1.f);
  cv::Mat desc(n, 64, CV_32F);
  for (int k = 0; k < n; ++k) {
    for (int d = 0; d < 64; ++d) desc.at<float>(k, d) = gauss(rng);
    cv::normalize(desc.row(k), desc.row(k));
  }
  std::vector<int> where(n);
  for (int k = 0; k < n; ++k) where[k] = k;
  if (scramble_target) std::shuffle(where.begin(), where.end(), rng);
  FeatureSet s, t;
  s.descriptors = desc.clone();
  t.descriptors = desc.clone();
  for (int k = 0; k < n; ++k) {
    for (int d = 0; d < 64; ++d) t.descriptors.at<float>(k, d) += 0.01f * gauss(rng);
    const int g = where[k];
    const Eigen::Vector3d ps = p.true_points_s[k];
    const Eigen::Vector3d pt = p.target_from_source * (p.inlier[g] ? p.true_points_s[g] : p.true_points_s[(g + 7) % n]);
    Keypoint ks, kt;
    ks.x = p.pixels_s[k].x(), ks.y = p.pixels_s[k].y(), ks.size = 10.f, ks.angle_deg = 0.f;
    kt.x = p.pixels_t[g].x(), kt.y = p.pixels_t[g].y(), kt.size = 10.f, kt.angle_deg = 0.f;
    s.keypoints.push_back(ks);
    t.keypoints.push_back(kt);
    s.depth_m.push_back(static_cast<float>(ps.z()));
    t.depth_m.push_back(static_cast<float>(pt.z()));
    s.points_cam.push_back(ps.cast<float>());
    t.points_cam.push_back(pt.cast<float>());
  }
  f.source = PrepareFrame(s, p.depth_s, p.intrinsics, chain);
  f.target = PrepareFrame(t, p.depth_t, p.intrinsics, chain);
  return f;
}

LoopVerificationOptions Options() {
  LoopVerificationOptions o;
  o.pair_chain.filters.steps = {"lift",
                                "ransac"};  // the geometric gates under test; the 2-D filters have their own tests
  return o;
}

LoopVerification Verify(const Fixture& f, const LoopVerificationOptions& o) {
  return VerifyPair(f.source, f.target, {3, 40}, 99, f.pair.intrinsics, PointNoiseModel{}, o);
}

TEST(RetrievalVerifyPair, AcceptsTheTruePairWithItsMotion) {
  const LoopVerificationOptions o = Options();
  const Fixture f = MakeFixture(false, o.pair_chain.filters);
  const LoopVerification v = Verify(f, o);
  EXPECT_TRUE(v.accepted) << v.reason;
  EXPECT_EQ(v.reason, "accepted");
  EXPECT_EQ(v.status, "ok");
  EXPECT_GT(v.matches, 350);
  EXPECT_GE(v.score.score, o.score.accept_threshold);
  ASSERT_TRUE(v.edge.ok);
  EXPECT_EQ(v.edge.pair.i, 3u);
  EXPECT_EQ(v.edge.pair.j, 40u);
  const Rigid3d err = v.edge.j_from_i.Inverse() * f.pair.target_from_source;
  EXPECT_LT(err.translation.norm(), 1e-3);
  EXPECT_LT(err.AngleRad() * 180 / M_PI, 0.05);
  // The kept matches are (nearly) the true ones, and they are the fit's input.
  int wrong = 0;
  for (const Match& m : v.kept_matches) wrong += !f.pair.inlier[m.t] || m.s != m.t;
  EXPECT_GE(v.kept_matches.size(), 250u);
  EXPECT_LE(wrong, 3);
  EXPECT_EQ(v.edge.correspondences, static_cast<int>(v.kept_matches.size()));
}

TEST(RetrievalVerifyPair, RejectsMatchingDescriptorsOnTheWrongGeometry) {
  const LoopVerificationOptions o = Options();
  const Fixture f = MakeFixture(true, o.pair_chain.filters);
  const LoopVerification v = Verify(f, o);
  EXPECT_GT(v.matches, 350);  // the descriptors still match one to one
  EXPECT_FALSE(v.accepted);
  EXPECT_NE(v.reason, "accepted");
  EXPECT_TRUE(v.kept_matches.empty() || !v.edge.ok || v.edge.inliers < o.min_inliers) << v.reason;
}

TEST(RetrievalVerifyPair, EachGateNamesItsReason) {
  LoopVerificationOptions o = Options();
  const Fixture f = MakeFixture(false, o.pair_chain.filters);
  LoopVerificationOptions strict_score = o;
  strict_score.score.accept_threshold = 1.0;
  EXPECT_EQ(Verify(f, strict_score).reason, "score_below_threshold");
  LoopVerificationOptions many = o;
  many.min_inliers = 100000;
  const LoopVerification v = Verify(f, many);
  EXPECT_EQ(v.reason, "too_few_fit_inliers");
  EXPECT_TRUE(v.edge.ok);
  EXPECT_FALSE(v.accepted);
  LoopVerificationOptions tight = o;
  tight.max_inlier_rmse_m = 0.0;
  EXPECT_EQ(Verify(f, tight).reason, "fit_rmse_too_high");
  // ICP refinement asks for the depth images only once S has passed.
  LoopVerificationOptions icp = o;
  icp.alignment.refine = PairRefinement::kIcp;
  icp.score.accept_threshold = 1.0;
  int loads = 0;
  VerifyPair(f.source, f.target, {3, 40}, 99, f.pair.intrinsics, PointNoiseModel{}, icp, [&] {
    ++loads;
    return PairFrames{};
  });
  EXPECT_EQ(loads, 0);
}

}  // namespace
}  // namespace recon
