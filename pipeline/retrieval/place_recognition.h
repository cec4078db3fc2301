// Place recognition for RGB-D keyframes: a bag-of-visual-words global descriptor and the ranking
// of earlier keyframes as loop-closure candidates (the cheap first step of seed 004's place
// recognition; candidates are then verified by matching, the filter chain, RANSAC and the score S
// of loop_score.h).
//
// Global descriptor (our choice for RGB-D frames; seed 004's coverage-area feature is for laser
// scans): a vocabulary of K visual words is trained per session by k-means (k-means++ seeding
// from a seeded mt19937_64, Lloyd iterations, squared Euclidean distance) on a deterministic
// subsample of the keyframes' local descriptors (float descriptors as they are; binary ones
// unpacked to 0/1 per bit). A frame's descriptor is its word histogram weighted by TF-IDF
// (tf = count / keypoints, idf = ln((N + 1) / frames containing the word): a word seen in every
// frame still counts a little), L2-normalised; the
// similarity of two frames is the dot product (cosine, in [0, 1]).
// Ranking: for query keyframe q, the keyframes c with order[q] - order[c] >= min_separation (order:
// e.g. the frame's position in the session), by
// similarity descending (ties: earlier position first); the first top_k with similarity >=
// min_similarity are candidates.
// Index (no all-pairs scoring): the descriptors are grouped in session order into clusters, each
// led by its first descriptor; a descriptor joins the most similar leader when its cosine to it is
// >= cluster_similarity, else leads a new cluster. A query visits the clusters by its similarity
// to their leaders and skips a cluster whose upper bound (angle to the leader minus the cluster's
// largest member angle, spherical triangle inequality) is below the k-th best similarity so far
// (or min_similarity), and stops when no later cluster's bound reaches it: the result is then the
// exhaustive ranking's, bit for bit. A query also stops after max_scored members (the per-query
// budget): then it is the best of what was scored, and counted as budget-limited. Cost per query
// (and per keyframe clustered): one dot product per cluster, plus at most max_scored; the clusters
// grow with the places seen, not with how often they are revisited.
// Measured: tests/unit/retrieval_place_recognition_test.cc (synthetic loop: the true revisit is in
// the top K; the index equals the exhaustive ranking; with a budget the revisits are still found);
// sessions: benchmarks/runtime/results/2026-12-18-scale.md. Determinism: bit-identical for any
// thread count (no threads inside; the order of the inputs fixes everything). Failure behaviour: bad options throw
// ConfigError; descriptors of different widths or kinds throw InputError("place_recognition", ...).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/config/options.h"

namespace recon {

struct VocabularyOptions {
  int words = 256;                       // K visual words; >= 2
  int max_training_descriptors = 20000;  // subsample (every n-th descriptor) to at most this many; >= words
  int iterations = 10;                   // Lloyd iterations; >= 1
  void Check() const;                    // ConfigError("...", "loops.vocabulary.<field>")
};

class BowVocabulary {
 public:
  // descriptors: one CV_32F or CV_8U matrix (rows = keypoints) per keyframe, all of the same width.
  static BowVocabulary Train(const std::vector<cv::Mat>& descriptors, const VocabularyOptions& options, uint64_t seed);
  // The same in pieces, for descriptors streamed from files: Train uses every TrainingStep-th row
  // over all frames in order (total = the frames' rows), and TrainOnSample on those rows (one
  // matrix of the frames' type and width) gives the same vocabulary.
  static int64_t TrainingStep(int64_t total, const VocabularyOptions& options);
  static BowVocabulary TrainOnSample(const cv::Mat& sample, const VocabularyOptions& options, uint64_t seed);
  int words() const { return static_cast<int>(centres_.rows()); }
  // Word index of each row of desc (nearest centre).
  std::vector<int> Assign(const cv::Mat& desc) const;
  // TF-IDF weighted, L2-normalised histograms, one per frame (idf from these frames).
  std::vector<Eigen::VectorXf> Describe(const std::vector<cv::Mat>& descriptors) const;
  // Describe in pieces: a frame's term frequencies, then all frames' weighted together.
  Eigen::VectorXf TermFrequencies(const cv::Mat& desc) const;
  static std::vector<Eigen::VectorXf> WeightTermFrequencies(std::vector<Eigen::VectorXf> tf);

 private:
  Eigen::MatrixXf centres_;  // K x D
  bool binary_ = false;
  int width_ = 0;  // columns of the input descriptor matrices
};

// Float rows of a descriptor matrix (binary: one 0/1 value per bit, most significant bit first).
Eigen::MatrixXf DescriptorsAsFloat(const cv::Mat& desc);

struct LoopCandidate {
  int query = 0;      // keyframe position (index into the descriptors)
  int candidate = 0;  // earlier keyframe position
  int rank = 0;       // 1 = most similar
  double similarity = 0;
};

struct LoopIndexOptions {
  double cluster_similarity = 0.8;  // cosine to a cluster's leader to join it; in (0, 1]
  int max_scored = 1000;            // members scored per query at most; 0 = no budget (exhaustive)
  void Check() const;               // ConfigError("...", "<field>")
};

struct LoopRankingStats {
  int64_t queries = 0;
  int64_t clusters = 0;
  int64_t scored = 0;          // similarities computed over all queries
  int64_t eligible = 0;        // what the exhaustive ranking would have computed
  int64_t budget_limited = 0;  // queries stopped by max_scored (their result may differ from the exhaustive one)
};

// For every query position, its candidates as described above, queries in order.
// order: one increasing value per descriptor (same length); descriptors L2-normalised or zero.
std::vector<LoopCandidate> RankLoopCandidates(const std::vector<Eigen::VectorXf>& descriptors,
                                              const std::vector<int>& order, int min_separation, int top_k,
                                              double min_similarity, const LoopIndexOptions& index = {},
                                              LoopRankingStats* stats = nullptr);

template <class V> void Visit(V& v, LoopIndexOptions& o) {
  Limits above_zero_to_one = Range(0, 1);  // (0, 1]: a cosine of 0 would put every keyframe in one cluster
  above_zero_to_one.min_open = true;
  v("cluster_similarity", o.cluster_similarity, "", "BoW cosine to a cluster's leader to join its cluster",
    above_zero_to_one);
  v("max_scored", o.max_scored, "", "keyframes scored per query at most (0 = all)", Min(0));
}

template <class V> void Visit(V& v, VocabularyOptions& o) {
  v("words", o.words, "", "visual words (k-means centres)", Min(2));
  v("max_training_descriptors", o.max_training_descriptors, "", "k-means on at most this many descriptors", Min(2));
  v("iterations", o.iterations, "", "Lloyd iterations", Min(1));
}

}  // namespace recon
