// Place-recognition score S (seed 004, eqs. 8-11) against values computed by hand.
#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/core/error.h"
#include "pipeline/retrieval/loop_score.h"

namespace recon {
namespace {

const double kT15 = std::tan(1.5 * M_PI / 180.0);  // a ray 1.5 degrees off the z axis
const double kT5 = std::tan(5.0 * M_PI / 180.0);   // 5 degrees: outside the 3-degree cone

// candidate_from_query: 90 degrees about z, then 1 m along x. The test states the wanted p'' in
// the candidate frame and maps it back to the query frame with the inverse transform.
Rigid3d CandidateFromQuery() {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(1, 0, 0));
}

struct Pairs {
  std::vector<Eigen::Vector3d> query, candidate;
  void Add(const Eigen::Vector3d& p2_in_candidate, const Eigen::Vector3d& p1) {
    query.push_back(CandidateFromQuery().Inverse() * p2_in_candidate);
    candidate.push_back(p1);
  }
};

TEST(OptimLoopScore, HandComputedMixedExample) {
  // D_max = 4 m, Theta = 3 deg, N = 3, so the range weight is w(D) = 1 / (1 + (D / 4)^6):
  //   w(2) = 1 / (1 + 1/64) = 64/65,  w(4) = 1/2.
  // A: p' = (0,0,2), p'' = (0,0,2):              angle 0,            min D 2 -> s = 64/65
  // B: p' = (0,0,2), p'' = (2 tan 1.5deg, 0, 2): angle 1.5 deg,      min D 2 -> s = (1 - 1.5/3) 64/65 = 32/65
  //    (D'' = 2 / cos 1.5deg = 2.0007 > D' = 2, so min is D' = 2)
  // C: p' = (0,0,4), p'' = (0,0,2):              angle 0, min(2, 4) = 2      -> s = 64/65
  // D: p' = (0,0,2), p'' = (2 tan 5deg, 0, 2):   angle 5 deg > 3: invalid    -> s = 0
  // E: p' = (0,0,4), p'' = (0,0,4):              angle 0,            min D 4 -> s = 1/2
  // Valid n = 4, sum = 160/65 + 1/2 = 2.961538...; n < 17, penalty exp(-(4-17)^2 / 9) = exp(-169/9).
  // S = 2.961538 / 4 * exp(-18.7778) = 0.740385 * 6.997e-9 = 5.18e-9.
  Pairs p;
  p.Add({0, 0, 2}, {0, 0, 2});
  p.Add({2 * kT15, 0, 2}, {0, 0, 2});
  p.Add({0, 0, 2}, {0, 0, 4});
  p.Add({2 * kT5, 0, 2}, {0, 0, 2});
  p.Add({0, 0, 4}, {0, 0, 4});
  LoopScoreOptions o;
  o.d_max_m = 4.0;
  const LoopScoreResult r = ScoreCandidateTransform(p.query, p.candidate, CandidateFromQuery(), o);
  ASSERT_EQ(r.s.size(), 5u);
  EXPECT_NEAR(r.s[0], 64.0 / 65, 1e-12);
  EXPECT_NEAR(r.s[1], 32.0 / 65, 1e-9);
  EXPECT_NEAR(r.s[2], 64.0 / 65, 1e-12);
  EXPECT_EQ(r.s[3], 0.0);
  EXPECT_NEAR(r.s[4], 0.5, 1e-12);
  EXPECT_EQ(r.num_valid, 4);
  EXPECT_EQ(r.num_pairs, 5);
  EXPECT_NEAR(r.sum_s, 2.9615384615384617, 1e-9);
  EXPECT_NEAR(r.penalty, 6.99705e-9, 1e-13);
  EXPECT_NEAR(r.score, 5.1805e-9, 1e-12);
  EXPECT_FALSE(r.accepted);

  // D_max from the data: the largest |p'| is 4, the same numbers.
  o.d_max_m = 0;
  const LoopScoreResult r2 = ScoreCandidateTransform(p.query, p.candidate, CandidateFromQuery(), o);
  EXPECT_DOUBLE_EQ(r2.d_max_m, 4.0);
  EXPECT_NEAR(r2.sum_s, r.sum_s, 1e-12);
}

TEST(OptimLoopScore, PenaltyBelowSeventeenValidPairsAndAcceptance) {
  // 16 pairs of type A (s = 64/65 each, D_max 4) plus 4 invalid ones (type D):
  //   n = 16, S = (16 * 64/65) / 16 * exp(-(16-17)^2 / 9) = 0.984615 * 0.894839 = 0.881072 -> accepted.
  // With 17 valid pairs there is no penalty: S = 64/65 = 0.984615.
  // Dividing by all pairs instead (17 valid of 21): S = 17 * 64/65 / 21 = 0.797070.
  LoopScoreOptions o;
  o.d_max_m = 4.0;
  Pairs p;
  for (int k = 0; k < 16; ++k) p.Add({0, 0, 2}, {0, 0, 2});
  for (int k = 0; k < 4; ++k) p.Add({2 * kT5, 0, 2}, {0, 0, 2});
  LoopScoreResult r = ScoreCandidateTransform(p.query, p.candidate, CandidateFromQuery(), o);
  EXPECT_EQ(r.num_valid, 16);
  EXPECT_NEAR(r.score, 0.8810724, 1e-6);
  EXPECT_TRUE(r.accepted);

  p.Add({0, 0, 2}, {0, 0, 2});
  r = ScoreCandidateTransform(p.query, p.candidate, CandidateFromQuery(), o);
  EXPECT_EQ(r.num_valid, 17);
  EXPECT_EQ(r.penalty, 1.0);
  EXPECT_NEAR(r.score, 64.0 / 65, 1e-12);

  o.normalise_by_all = true;
  r = ScoreCandidateTransform(p.query, p.candidate, CandidateFromQuery(), o);
  EXPECT_NEAR(r.score, 0.7970696, 1e-6);

  // The threshold is inclusive (S >= 0.5): at exactly S the candidate is accepted.
  o.normalise_by_all = false;
  o.accept_threshold = 64.0 / 65;
  EXPECT_TRUE(ScoreCandidateTransform(p.query, p.candidate, CandidateFromQuery(), o).accepted);
}

TEST(OptimLoopScore, WrongTransformScoresLowAndBestCandidateIsChosen) {
  // 40 correspondences spread over a scene; the true transform maps them onto each other.
  const Rigid3d truth = CandidateFromQuery();
  std::vector<Eigen::Vector3d> q, c;
  for (int k = 0; k < 40; ++k) {
    const Eigen::Vector3d pc(std::sin(0.7 * k) * 1.5, std::cos(1.3 * k) * 0.8, 1.0 + 0.1 * (k % 17));
    c.push_back(pc);
    q.push_back(truth.Inverse() * pc);
  }
  const Rigid3d wrong(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY())) * truth.rotation,
                      truth.translation + Eigen::Vector3d(0.3, 0, 0));
  const std::vector<Rigid3d> candidates = {wrong, truth, wrong};
  LoopScoreResult best;
  EXPECT_EQ(BestCandidateTransform(q, c, candidates, LoopScoreOptions{}, &best), 1);
  EXPECT_EQ(best.num_valid, 40);
  EXPECT_TRUE(best.accepted);
  EXPECT_GT(best.score, 0.5);
  const LoopScoreResult w = ScoreCandidateTransform(q, c, wrong, LoopScoreOptions{});
  EXPECT_LT(w.score, 0.1);
  EXPECT_FALSE(w.accepted);
  EXPECT_EQ(BestCandidateTransform(q, c, {}, LoopScoreOptions{}), -1);
}

TEST(OptimLoopScore, BadInputAndOptionsThrow) {
  EXPECT_THROW(ScoreCandidateTransform({Eigen::Vector3d(0, 0, 1)}, {}, Rigid3d()), InputError);
  EXPECT_THROW(ScoreCandidateTransform({Eigen::Vector3d(0, 0, NAN)}, {Eigen::Vector3d(0, 0, 1)}, Rigid3d()),
               InputError);
  // A point at the sensor origin has no ray: invalid, no crash.
  const LoopScoreResult r = ScoreCandidateTransform({Eigen::Vector3d::Zero()}, {Eigen::Vector3d(0, 0, 1)}, Rigid3d());
  EXPECT_EQ(r.num_valid, 0);
  EXPECT_EQ(r.score, 0.0);
  LoopScoreOptions o;
  o.cone_angle_deg = 0;
  try {
    o.Check();
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "loop_score.cone_angle_deg");
  }
  o = LoopScoreOptions{};
  o.accept_threshold = 1.5;
  EXPECT_THROW(o.Check(), ConfigError);
}

}  // namespace
}  // namespace recon
