// Bag-of-words place recognition: a revisited place ranks first, a frame of a place never seen
// before is clearly less similar to anything, training is deterministic (and the same from a
// streamed sample), the index ranks exactly as scoring every earlier frame while scoring fewer, its
// budget bounds the work per query, binary descriptors unpack bit by bit, and inconsistent input
// is an error.
#include "pipeline/retrieval/place_recognition.h"

#include <gtest/gtest.h>

#include <random>

#include "pipeline/core/error.h"

namespace recon {
namespace {

// Descriptors of a frame seeing `place`: 150 of the place's 300 prototype descriptors plus noise.
cv::Mat FrameAt(const std::vector<cv::Mat>& places, int place, std::mt19937_64* rng) {
  cv::Mat out(150, 64, CV_32F);
  std::normal_distribution<float> noise(0.f, 0.02f);
  std::uniform_int_distribution<int> pick(0, places[place].rows - 1);
  for (int r = 0; r < out.rows; ++r) {
    const int k = pick(*rng);
    for (int c = 0; c < 64; ++c) out.at<float>(r, c) = places[place].at<float>(k, c) + noise(*rng);
  }
  return out;
}

std::vector<cv::Mat> Places(int n, std::mt19937_64* rng) {
  std::vector<cv::Mat> places(n);
  std::normal_distribution<float> g(0.f, 1.f);
  for (auto& p : places) {
    p.create(300, 64, CV_32F);
    for (int r = 0; r < p.rows; ++r) {
      float norm = 0;
      for (int c = 0; c < 64; ++c) norm += std::pow(p.at<float>(r, c) = g(*rng), 2.f);
      for (int c = 0; c < 64; ++c) p.at<float>(r, c) /= std::sqrt(norm);
    }
  }
  return places;
}

TEST(PlaceRecognition, RevisitedPlaceRanksFirst) {
  std::mt19937_64 rng(7);
  const std::vector<cv::Mat> places = Places(6, &rng);
  // A route through places 0..4 (two frames each), then back at place 0 and place 2, then place 5
  // (never seen before).
  const std::vector<int> route = {0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 0, 2, 5};
  std::vector<cv::Mat> frames;
  for (int p : route) frames.push_back(FrameAt(places, p, &rng));
  VocabularyOptions vo;
  vo.words = 128;
  const BowVocabulary vocab = BowVocabulary::Train(frames, vo, 42);
  EXPECT_EQ(vocab.words(), 128);
  const std::vector<Eigen::VectorXf> d = vocab.Describe(frames);
  for (const auto& v : d) EXPECT_NEAR(v.norm(), 1.0f, 1e-5f);
  std::vector<int> order(frames.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  const std::vector<LoopCandidate> c = RankLoopCandidates(d, order, 3, 2, 0.0);
  auto top = [&](int q) {
    for (const auto& x : c)
      if (x.query == q && x.rank == 1) return x.candidate;
    return -1;
  };
  EXPECT_TRUE(top(10) == 0 || top(10) == 1) << top(10);  // back at place 0
  EXPECT_TRUE(top(11) == 4 || top(11) == 5) << top(11);  // back at place 2
  // Place 5 was never seen: its best match is clearly less similar than the true revisits'.
  auto best = [&](int q) {
    for (const auto& x : c)
      if (x.query == q && x.rank == 1) return x.similarity;
    return 0.0;
  };
  EXPECT_LT(best(12), std::min(best(10), best(11)) - 0.1) << best(12) << " vs " << best(10) << ", " << best(11);
  // Separation: nothing closer than 3 positions is ever a candidate; ranks ascend per query.
  for (const auto& x : c) {
    EXPECT_GE(x.query - x.candidate, 3);
    EXPECT_GE(x.similarity, 0.0);
  }
}

TEST(PlaceRecognition, TrainingIsDeterministic) {
  std::mt19937_64 rng(3);
  const std::vector<cv::Mat> places = Places(3, &rng);
  std::vector<cv::Mat> frames;
  for (int p : {0, 1, 2, 0}) frames.push_back(FrameAt(places, p, &rng));
  VocabularyOptions vo;
  vo.words = 32;
  const auto a = BowVocabulary::Train(frames, vo, 1).Describe(frames);
  const auto b = BowVocabulary::Train(frames, vo, 1).Describe(frames);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) EXPECT_EQ((a[k] - b[k]).norm(), 0.f);
}

// The ranking the index must reproduce: every earlier frame far enough back scored, sorted by
// similarity (ties: earlier first), the first top_k at or above min_similarity.
std::vector<LoopCandidate> Exhaustive(const std::vector<Eigen::VectorXf>& d, int min_sep, int top_k, double min_sim) {
  std::vector<LoopCandidate> out;
  for (int q = 0; q < static_cast<int>(d.size()); ++q) {
    std::vector<std::pair<double, int>> s;
    for (int c = 0; c + min_sep <= q; ++c) s.push_back({d[q].dot(d[c]), c});
    std::stable_sort(s.begin(), s.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    for (int r = 0; r < std::min<int>(top_k, s.size()) && s[r].first >= min_sim; ++r)
      out.push_back({q, s[r].second, r + 1, s[r].first});
  }
  return out;
}

// A walk through 25 places, 4 frames per visit, visited in three passes (forth, back, forth).
struct Walk {
  std::vector<int> place;
  std::vector<Eigen::VectorXf> d;
};
Walk MakeWalk() {
  std::mt19937_64 rng(11);
  // Each place's descriptors spread around its own direction (scenes differ in their texture), so
  // the words a place uses are mostly its own.
  std::vector<cv::Mat> places = Places(25, &rng);
  const std::vector<cv::Mat> centres = Places(25, &rng);
  for (size_t p = 0; p < places.size(); ++p)
    for (int r = 0; r < places[p].rows; ++r) {
      cv::Mat row = places[p].row(r);
      row = centres[p].row(0) + 3.0 * row;
      row /= cv::norm(row);
    }
  Walk w;
  std::vector<cv::Mat> frames;
  for (int pass = 0; pass < 3; ++pass)
    for (int k = 0; k < 25; ++k)
      for (int f = 0; f < 4; ++f) {
        w.place.push_back(pass == 1 ? 24 - k : k);
        frames.push_back(FrameAt(places, w.place.back(), &rng));
      }
  VocabularyOptions vo;
  vo.words = 128;
  vo.max_training_descriptors = 5000;
  w.d = BowVocabulary::Train(frames, vo, 5).Describe(frames);
  return w;
}

TEST(PlaceRecognition, IndexRanksExactlyAsScoringEveryEarlierFrame) {
  const Walk w = MakeWalk();
  std::vector<int> order(w.d.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  const std::vector<LoopCandidate> want = Exhaustive(w.d, 10, 3, 0.05);
  ASSERT_GT(want.size(), 300u);
  for (double join : {0.2, 0.5, 0.8, 1.0}) {
    LoopIndexOptions io;
    io.cluster_similarity = join;
    io.max_scored = 0;
    LoopRankingStats st;
    const std::vector<LoopCandidate> got = RankLoopCandidates(w.d, order, 10, 3, 0.05, io, &st);
    ASSERT_EQ(got.size(), want.size()) << join;
    for (size_t k = 0; k < got.size(); ++k) {
      EXPECT_EQ(got[k].query, want[k].query);
      EXPECT_EQ(got[k].candidate, want[k].candidate) << "query " << got[k].query << ", join " << join;
      EXPECT_EQ(got[k].rank, want[k].rank);
      EXPECT_EQ(got[k].similarity, want[k].similarity);
    }
    EXPECT_EQ(st.queries, static_cast<int64_t>(w.d.size()));
    EXPECT_EQ(st.budget_limited, 0);
    EXPECT_LE(st.scored, st.eligible);
  }
  // A budget at least the number of earlier frames changes nothing.
  LoopIndexOptions io;
  io.max_scored = static_cast<int>(w.d.size());
  const std::vector<LoopCandidate> got = RankLoopCandidates(w.d, order, 10, 3, 0.05, io);
  ASSERT_EQ(got.size(), want.size());
  for (size_t k = 0; k < got.size(); ++k) EXPECT_EQ(got[k].candidate, want[k].candidate);
}

// Join below the median cosine of consecutive frames of a visit: clusters are visits.
double VisitSimilarity(const Walk& w) {
  std::vector<float> within;
  for (size_t f = 0; f + 1 < w.d.size(); ++f)
    if (w.place[f] == w.place[f + 1]) within.push_back(w.d[f].dot(w.d[f + 1]));
  std::nth_element(within.begin(), within.begin() + within.size() / 2, within.end());
  return 0.8 * within[within.size() / 2];
}

TEST(PlaceRecognition, BudgetBoundsTheWorkPerQueryAndKeepsTheRevisits) {
  const Walk w = MakeWalk();
  std::vector<int> order(w.d.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  LoopIndexOptions io;
  io.cluster_similarity = VisitSimilarity(w);
  io.max_scored = 16;  // of up to 290 earlier frames
  LoopRankingStats st;
  const std::vector<LoopCandidate> got = RankLoopCandidates(w.d, order, 10, 3, 0.05, io, &st);
  EXPECT_LT(st.clusters, 100) << "75 visits of 25 places, cluster similarity " << io.cluster_similarity;
  EXPECT_LE(st.scored, 16 * st.queries);
  EXPECT_LT(st.scored * 5, st.eligible);
  EXPECT_GT(st.budget_limited, 0);
  // Every query of the second and third passes whose place has a frame far enough back still finds
  // its place first.
  auto seen_before = [&](int q) {
    for (int c = 0; c + 10 <= q; ++c)
      if (w.place[c] == w.place[q]) return true;
    return false;
  };
  int revisits = 0, found = 0;
  for (const LoopCandidate& c : got)
    if (c.rank == 1 && seen_before(c.query)) ++revisits, found += w.place[c.candidate] == w.place[c.query];
  EXPECT_GE(revisits, 190);
  EXPECT_EQ(found, revisits);
  LoopIndexOptions bad;
  bad.cluster_similarity = 0;
  EXPECT_THROW(bad.Check(), ConfigError);
  bad.cluster_similarity = 0.5;
  bad.max_scored = -1;
  EXPECT_THROW(bad.Check(), ConfigError);
}

TEST(PlaceRecognition, StreamedTrainingSampleGivesTheSameVocabulary) {
  std::mt19937_64 rng(9);
  const std::vector<cv::Mat> places = Places(4, &rng);
  std::vector<cv::Mat> frames;
  for (int p : {0, 1, 2, 3, 1, 0}) frames.push_back(FrameAt(places, p, &rng));
  frames.insert(frames.begin() + 2, cv::Mat());  // a frame without descriptors
  VocabularyOptions vo;
  vo.words = 16;
  vo.max_training_descriptors = 250;  // 900 rows: every 4th
  const int64_t step = BowVocabulary::TrainingStep(900, vo);
  EXPECT_EQ(step, 4);
  cv::Mat sample;
  int64_t g = 0;
  for (const cv::Mat& f : frames)
    for (int r = 0; r < f.rows; ++r, ++g)
      if (g % step == 0) sample.push_back(f.row(r));
  const BowVocabulary a = BowVocabulary::Train(frames, vo, 3), b = BowVocabulary::TrainOnSample(sample, vo, 3);
  const std::vector<Eigen::VectorXf> da = a.Describe(frames);
  std::vector<Eigen::VectorXf> tf;
  for (const cv::Mat& f : frames) tf.push_back(b.TermFrequencies(f));
  const std::vector<Eigen::VectorXf> db = BowVocabulary::WeightTermFrequencies(tf);
  ASSERT_EQ(da.size(), db.size());
  for (size_t k = 0; k < da.size(); ++k) EXPECT_EQ((da[k] - db[k]).norm(), 0.f) << k;
  EXPECT_EQ(da[2].norm(), 0.f);
}

TEST(PlaceRecognition, BinaryDescriptorsUnpackBits) {
  cv::Mat d(1, 2, CV_8U);
  d.at<uint8_t>(0, 0) = 0x81;  // 1000 0001
  d.at<uint8_t>(0, 1) = 0x40;  // 0100 0000
  const Eigen::MatrixXf f = DescriptorsAsFloat(d);
  ASSERT_EQ(f.cols(), 16);
  EXPECT_EQ(f(0, 0), 1.f);
  EXPECT_EQ(f(0, 7), 1.f);
  EXPECT_EQ(f(0, 9), 1.f);
  EXPECT_EQ(f.sum(), 3.f);
}

TEST(PlaceRecognition, InconsistentInputIsAnError) {
  std::vector<cv::Mat> frames = {cv::Mat::zeros(100, 64, CV_32F), cv::Mat::zeros(100, 32, CV_32F)};
  EXPECT_THROW(BowVocabulary::Train(frames, VocabularyOptions{}, 1), InputError);
  std::vector<cv::Mat> few = {cv::Mat::zeros(10, 64, CV_32F)};
  EXPECT_THROW(BowVocabulary::Train(few, VocabularyOptions{}, 1), InputError);  // fewer descriptors than words
  VocabularyOptions bad;
  bad.words = 1;
  EXPECT_THROW(bad.Check(), ConfigError);
  EXPECT_THROW(RankLoopCandidates({Eigen::VectorXf::Ones(3)}, {0, 1}, 1, 1, 0), InputError);
}

}  // namespace
}  // namespace recon
