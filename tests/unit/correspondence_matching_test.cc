// Descriptor matching: ratio test, mutual check, Laplacian gating, binary Hamming, brute force vs
// k-d tree, OpenCV's BFMatcher as the reference, empty and malformed inputs.
#include <gtest/gtest.h>

#include <opencv2/features2d.hpp>
#include <random>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/matching.h"

namespace recon {
namespace {

cv::Mat Rows(const std::vector<std::vector<float>>& rows) {
  cv::Mat m(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()), CV_32F);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c) m.at<float>(r, c) = rows[r][c];
  return m;
}

// n target descriptors (unit 64-D), and sources: the first n_true are noisy copies of a permuted
// target, the rest random. truth[s] = matching target or -1.
void MakeDescriptorSets(int n, int n_true, float noise, uint64_t seed, cv::Mat* ds, cv::Mat* dt,
                        std::vector<int>* truth) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.f, 1.f);
  *dt = cv::Mat(n, 64, CV_32F);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < 64; ++c) dt->at<float>(r, c) = g(rng);
    cv::normalize(dt->row(r), dt->row(r));
  }
  std::vector<int> perm(n);
  for (int i = 0; i < n; ++i) perm[i] = i;
  std::shuffle(perm.begin(), perm.end(), rng);
  *ds = cv::Mat(n, 64, CV_32F);
  truth->assign(n, -1);
  for (int s = 0; s < n; ++s) {
    if (s < n_true) {
      for (int c = 0; c < 64; ++c) ds->at<float>(s, c) = dt->at<float>(perm[s], c) + noise * g(rng);
      (*truth)[s] = perm[s];
    } else {
      for (int c = 0; c < 64; ++c) ds->at<float>(s, c) = g(rng);
    }
    cv::normalize(ds->row(s), ds->row(s));
  }
}

TEST(CorrespondenceMatching, RatioTestRejectsAmbiguousMatches) {
  // s0 is almost equally close to t0 (0.1005) and t1 (0.102): ambiguous; s1 is close to t2 only.
  const cv::Mat dt = Rows({{1, 0, 0, 0}, {0.97f, 0.2f, 0, 0}, {0, 0, 1, 0}});
  const cv::Mat ds = Rows({{0.99f, 0.1f, 0, 0}, {0, 0, 0.95f, 0.05f}});
  MatchOptions o;
  o.mutual = false;
  MatchStats st;
  const std::vector<Match> m = MatchDescriptors(ds, dt, {}, {}, o, &st);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].s, 1);
  EXPECT_EQ(m[0].t, 2);
  EXPECT_NEAR(m[0].distance, std::sqrt(0.05f * 0.05f + 0.05f * 0.05f), 1e-5);
  EXPECT_EQ(st.queries, 2);
  EXPECT_EQ(st.ratio_rejected, 1);
  EXPECT_EQ(st.kept, 1);
  // Ratio 1 disables the test: s0 is kept with its nearest target t0.
  o.ratio = 1.f;
  const std::vector<Match> all = MatchDescriptors(ds, dt, {}, {}, o);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].s, 0);
  EXPECT_EQ(all[0].t, 0);
}

TEST(CorrespondenceMatching, MutualCheckKeepsOnlyTheMutualBest) {
  // Both sources are nearest to t0; s1 is closer to it, so only (1, 0) is mutual.
  const cv::Mat dt = Rows({{1, 0, 0}, {0, 0, 1}});
  const cv::Mat ds = Rows({{0.8f, 0.6f, 0}, {0.95f, 0.1f, 0}});
  MatchOptions o;
  o.ratio = 1.f;
  MatchStats st;
  std::vector<Match> m = MatchDescriptors(ds, dt, {}, {}, o, &st);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].s, 1);
  EXPECT_EQ(m[0].t, 0);
  EXPECT_EQ(st.mutual_rejected, 1);
  o.mutual = false;
  m = MatchDescriptors(ds, dt, {}, {}, o);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].t, 0);
  EXPECT_EQ(m[1].t, 0);
}

TEST(CorrespondenceMatching, LaplacianGatingOnlyComparesEqualSigns) {
  // s0's nearest target t0 has the other Laplacian sign: gated, s0 matches t1.
  const cv::Mat dt = Rows({{1, 0, 0}, {0.7f, 0.7f, 0}, {0, 0, 1}});
  const cv::Mat ds = Rows({{0.99f, 0.1f, 0}});
  MatchOptions o;
  o.ratio = 1.f;
  std::vector<Match> m = MatchDescriptors(ds, dt, {1}, {-1, 1, -1}, o);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].t, 1);
  // Without gating (or with use_laplacian = false) t0 wins.
  m = MatchDescriptors(ds, dt, {}, {}, o);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].t, 0);
  o.use_laplacian = false;
  m = MatchDescriptors(ds, dt, {1}, {-1, 1, -1}, o);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].t, 0);
  // No target of the same sign: no candidate.
  o.use_laplacian = true;
  MatchStats st;
  m = MatchDescriptors(ds, dt, {1}, {-1, -1, -1}, o, &st);
  EXPECT_TRUE(m.empty());
  EXPECT_EQ(st.no_candidate, 1);
}

TEST(CorrespondenceMatching, BinaryDescriptorsUseHammingDistance) {
  cv::Mat dt(3, 32, CV_8U, cv::Scalar(0)), ds(2, 32, CV_8U, cv::Scalar(0));
  dt.row(1).setTo(0xFF);
  dt.at<uchar>(2, 0) = 0x0F;  // 4 bits from zero
  ds.at<uchar>(0, 0) = 0x07;  // 3 bits from zero, 1 from t2: nearest t2 (1), second t0 (3)
  ds.row(1).setTo(0xFF);
  ds.at<uchar>(1, 5) = 0xFE;  // 1 bit from t1
  MatchOptions o;
  o.ratio = 0.5f;                   // s0: 1 < 0.5 * 3 -> kept
  o.method = MatchMethod::kKdTree;  // ignored for binary: brute-force Hamming
  const std::vector<Match> m = MatchDescriptors(ds, dt, {}, {}, o);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].s, 0);
  EXPECT_EQ(m[0].t, 2);
  EXPECT_FLOAT_EQ(m[0].distance, 1.f);
  EXPECT_EQ(m[1].t, 1);
  EXPECT_FLOAT_EQ(m[1].distance, 1.f);
}

TEST(CorrespondenceMatching, ZeroDescriptorsGiveNoMatchesAndNoError) {
  const cv::Mat some = Rows({{1, 0}, {0, 1}});
  const cv::Mat none(0, 2, CV_32F);
  MatchStats st;
  EXPECT_TRUE(MatchDescriptors(none, some, {}, {1, 1}, MatchOptions{}, &st).empty());
  EXPECT_EQ(st.queries, 0);
  EXPECT_TRUE(MatchDescriptors(some, none, {1, 1}, {}, MatchOptions{}, &st).empty());
  EXPECT_EQ(st.queries, 2);
  EXPECT_EQ(st.no_candidate, 2);
  EXPECT_TRUE(MatchDescriptors(cv::Mat(), cv::Mat(), {}, {}, MatchOptions{}).empty());
}

TEST(CorrespondenceMatching, MalformedInputsThrowInputError) {
  const cv::Mat f2 = Rows({{1, 0}, {0, 1}});
  const cv::Mat f3 = Rows({{1, 0, 0}});
  EXPECT_THROW(MatchDescriptors(f2, f3, {}, {}, MatchOptions{}), InputError);
  cv::Mat b2(2, 2, CV_8U, cv::Scalar(0));
  EXPECT_THROW(MatchDescriptors(f2, b2, {}, {}, MatchOptions{}), InputError);
  EXPECT_THROW(MatchDescriptors(f2, f2, {1}, {1, 1}, MatchOptions{}), InputError);
  cv::Mat d64(2, 2, CV_64F, cv::Scalar(0));
  EXPECT_THROW(MatchDescriptors(d64, d64, {}, {}, MatchOptions{}), InputError);
}

TEST(CorrespondenceMatching, OptionsCheckNamesTheKey) {
  MatchOptions o;
  EXPECT_NO_THROW(o.Check());
  o.ratio = 0.f;
  try {
    o.Check();
    FAIL() << "ratio 0 accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "ratio");
  }
  o = MatchOptions{};
  o.kdtree_checks = 0;
  EXPECT_THROW(o.Check(), ConfigError);
}

TEST(CorrespondenceMatching, BruteForceAgreesWithOpenCvBFMatcher) {
  cv::Mat ds, dt;
  std::vector<int> truth;
  MakeDescriptorSets(400, 280, 0.15f, 3, &ds, &dt, &truth);
  MatchOptions o;
  o.mutual = false;
  const std::vector<Match> ours = MatchDescriptors(ds, dt, {}, {}, o);
  // Reference: OpenCV knnMatch(k=2) with the same ratio rule.
  cv::BFMatcher bf(cv::NORM_L2);
  std::vector<std::vector<cv::DMatch>> knn;
  bf.knnMatch(ds, dt, knn, 2);
  std::vector<Match> ref;
  for (const auto& k : knn)
    if (k.size() == 2 && k[0].distance < o.ratio * k[1].distance)
      ref.push_back({k[0].queryIdx, k[0].trainIdx, k[0].distance});
  ASSERT_EQ(ours.size(), ref.size());
  for (size_t i = 0; i < ours.size(); ++i) {
    EXPECT_EQ(ours[i].s, ref[i].s);
    EXPECT_EQ(ours[i].t, ref[i].t);
    EXPECT_NEAR(ours[i].distance, ref[i].distance, 1e-4);
  }
  // And with the cross check, against BFMatcher's crossCheck (no ratio test).
  o.mutual = true;
  o.ratio = 1.f;
  const std::vector<Match> mutual = MatchDescriptors(ds, dt, {}, {}, o);
  cv::BFMatcher cross(cv::NORM_L2, true);
  std::vector<cv::DMatch> cm;
  cross.match(ds, dt, cm);
  ASSERT_EQ(mutual.size(), cm.size());
  for (size_t i = 0; i < cm.size(); ++i) {
    EXPECT_EQ(mutual[i].s, cm[i].queryIdx);
    EXPECT_EQ(mutual[i].t, cm[i].trainIdx);
  }
}

// Exact ties: small-integer descriptors drawn from a few patterns make many squared distances
// exactly equal (integer arithmetic is exact in float whatever the summation order). Brute force
// must then behave as offering every pair in index order: the best is the lowest target index
// among equal minima, the second best equals it (so the ratio test rejects), and the mutual check
// uses the lowest source index. 300 sources cross the 256-row block; 203 targets leave a tail
// after the 8-wide scan.
TEST(CorrespondenceMatching, BruteForceTiesBehaveAsTheSequentialScan) {
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> value(0, 3), pattern(0, 29);
  std::vector<std::vector<float>> patterns(30, std::vector<float>(64));
  for (auto& p : patterns)
    for (float& v : p) v = static_cast<float>(value(rng));
  auto draw = [&](int n) {
    cv::Mat m(n, 64, CV_32F);
    for (int r = 0; r < n; ++r) {
      const std::vector<float>& p = patterns[pattern(rng)];
      for (int c = 0; c < 64; ++c) m.at<float>(r, c) = p[c] + (r % 7 == 0 && c == r % 64 ? 1.f : 0.f);
    }
    return m;
  };
  const cv::Mat ds = draw(300), dt = draw(203);
  auto d2 = [&](int s, int t) {
    float acc = 0.f;
    for (int c = 0; c < 64; ++c) {
      const float e = ds.at<float>(s, c) - dt.at<float>(t, c);
      acc += e * e;
    }
    return acc;
  };
  for (const float ratio : {1.f, 0.8f}) {
    for (const bool mutual : {true, false}) {
      MatchOptions o;
      o.ratio = ratio;
      o.mutual = mutual;
      o.method = MatchMethod::kBruteForce;
      const std::vector<Match> ours = MatchDescriptors(ds, dt, {}, {}, o);
      std::vector<std::pair<int, int>> ref;
      std::vector<int> rev_best(dt.rows, -1);
      std::vector<float> rev_d(dt.rows, std::numeric_limits<float>::infinity());
      for (int s = 0; s < ds.rows; ++s)
        for (int t = 0; t < dt.rows; ++t)
          if (d2(s, t) < rev_d[t]) {
            rev_d[t] = d2(s, t);
            rev_best[t] = s;
          }
      for (int s = 0; s < ds.rows; ++s) {
        int best = -1;
        float b1 = std::numeric_limits<float>::infinity(), b2 = b1;
        for (int t = 0; t < dt.rows; ++t) {
          const float d = d2(s, t);
          if (d < b1) {
            b2 = b1;
            b1 = d;
            best = t;
          } else if (d < b2) {
            b2 = d;
          }
        }
        if (ratio < 1.f && !(std::sqrt(b1) < ratio * std::sqrt(b2))) continue;
        if (mutual && rev_best[best] != s) continue;
        ref.push_back({s, best});
      }
      ASSERT_EQ(ours.size(), ref.size()) << "ratio " << ratio << " mutual " << mutual;
      for (size_t i = 0; i < ref.size(); ++i) {
        EXPECT_EQ(ours[i].s, ref[i].first);
        EXPECT_EQ(ours[i].t, ref[i].second);
      }
      if (ratio == 1.f) {
        EXPECT_GT(ref.size(), 20u);  // (with 0.8 nearly all are ties, rejected)
      }
    }
  }
}

TEST(CorrespondenceMatching, KdTreeFindsTheTrueMatchesDeterministically) {
  cv::Mat ds, dt;
  std::vector<int> truth;
  MakeDescriptorSets(1000, 700, 0.05f, 11, &ds, &dt, &truth);
  std::vector<int8_t> lap_s(1000), lap_t(1000);
  for (int i = 0; i < 1000; ++i) lap_t[i] = (i % 3 == 0) ? -1 : 1;
  for (int i = 0; i < 1000; ++i) lap_s[i] = truth[i] >= 0 ? lap_t[truth[i]] : ((i % 2) ? 1 : -1);
  MatchOptions o;
  const std::vector<Match> brute = MatchDescriptors(ds, dt, lap_s, lap_t, o);
  o.method = MatchMethod::kKdTree;
  const std::vector<Match> kd1 = MatchDescriptors(ds, dt, lap_s, lap_t, o);
  const std::vector<Match> kd2 = MatchDescriptors(ds, dt, lap_s, lap_t, o);
  EXPECT_EQ(kd1, kd2);
  auto correct = [&](const std::vector<Match>& m) {
    int c = 0;
    for (const Match& x : m) c += truth[x.s] == x.t;
    return c;
  };
  // The noisy copies are far closer than anything else: brute force finds (nearly) all of them.
  EXPECT_GE(correct(brute), 690);
  EXPECT_GE(correct(kd1), 0.95 * correct(brute));
  EXPECT_LE(brute.size() - correct(brute), 5u);
  for (size_t i = 1; i < kd1.size(); ++i) EXPECT_LT(kd1[i - 1].s, kd1[i].s);
  // Mutual: no target used twice.
  std::vector<int> used(1000, 0);
  for (const Match& x : kd1) EXPECT_EQ(used[x.t]++, 0);
}

}  // namespace
}  // namespace recon
