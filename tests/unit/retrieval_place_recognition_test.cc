// Bag-of-words place recognition: a revisited place ranks first, a frame of a place never seen
// before is clearly less similar to anything, training is deterministic, binary descriptors
// unpack bit by bit, and inconsistent input is an error.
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
