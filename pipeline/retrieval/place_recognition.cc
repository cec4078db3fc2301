#include "pipeline/retrieval/place_recognition.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "pipeline/core/error.h"

namespace recon {

void VocabularyOptions::Check() const {
  if (words < 2) throw ConfigError("must be >= 2, got " + std::to_string(words), "words");
  if (max_training_descriptors < words)
    throw ConfigError(
        "must be >= words (" + std::to_string(words) + "), got " + std::to_string(max_training_descriptors),
        "max_training_descriptors");
  if (iterations < 1) throw ConfigError("must be >= 1, got " + std::to_string(iterations), "iterations");
}

Eigen::MatrixXf DescriptorsAsFloat(const cv::Mat& desc) {
  if (desc.empty()) return Eigen::MatrixXf(0, 0);
  if (desc.type() == CV_32F) {
    Eigen::MatrixXf m(desc.rows, desc.cols);
    for (int r = 0; r < desc.rows; ++r) {
      const float* p = desc.ptr<float>(r);
      for (int c = 0; c < desc.cols; ++c) m(r, c) = p[c];
    }
    return m;
  }
  if (desc.type() != CV_8U) throw InputError("place_recognition", "descriptors must be CV_32F or CV_8U");
  Eigen::MatrixXf m(desc.rows, desc.cols * 8);
  for (int r = 0; r < desc.rows; ++r) {
    const uint8_t* p = desc.ptr<uint8_t>(r);
    for (int c = 0; c < desc.cols; ++c)
      for (int b = 0; b < 8; ++b) m(r, c * 8 + b) = static_cast<float>((p[c] >> (7 - b)) & 1);
  }
  return m;
}

namespace {

// Squared distances rows(x) x rows(c).
Eigen::MatrixXf SquaredDistances(const Eigen::MatrixXf& x, const Eigen::MatrixXf& c) {
  const Eigen::VectorXf xn = x.rowwise().squaredNorm();
  const Eigen::VectorXf cn = c.rowwise().squaredNorm();
  Eigen::MatrixXf d = -2.0f * (x * c.transpose());
  d.colwise() += xn;
  d.rowwise() += cn.transpose();
  return d;
}

std::vector<int> Nearest(const Eigen::MatrixXf& x, const Eigen::MatrixXf& c, std::vector<float>* dist = nullptr) {
  std::vector<int> out(x.rows(), 0);
  if (dist) dist->assign(x.rows(), 0.f);
  constexpr int kBlock = 2048;  // bounds the distance matrix
  for (Eigen::Index r0 = 0; r0 < x.rows(); r0 += kBlock) {
    const Eigen::Index n = std::min<Eigen::Index>(kBlock, x.rows() - r0);
    const Eigen::MatrixXf d = SquaredDistances(x.middleRows(r0, n), c);
    for (Eigen::Index r = 0; r < n; ++r) {
      Eigen::Index k = 0;
      const float v = d.row(r).minCoeff(&k);
      out[r0 + r] = static_cast<int>(k);
      if (dist) (*dist)[r0 + r] = std::max(0.f, v);
    }
  }
  return out;
}

}  // namespace

int64_t BowVocabulary::TrainingStep(int64_t total, const VocabularyOptions& o) {
  return std::max<int64_t>(1, (total + o.max_training_descriptors - 1) / o.max_training_descriptors);
}

BowVocabulary BowVocabulary::Train(const std::vector<cv::Mat>& descriptors, const VocabularyOptions& o, uint64_t seed) {
  o.Check();
  int64_t total = 0;
  int width = 0;
  bool binary = false;
  for (const cv::Mat& d : descriptors) {
    if (d.empty()) continue;
    if (width == 0) width = d.cols, binary = d.type() == CV_8U;
    if (d.cols != width || (d.type() == CV_8U) != binary)
      throw InputError("place_recognition", "keyframe descriptors differ in width or kind");
    total += d.rows;
  }
  if (total < o.words)
    throw InputError("place_recognition", "only " + std::to_string(total) +
                                              " descriptors in the keyframes, fewer than " + std::to_string(o.words) +
                                              " vocabulary words");
  const int64_t step = TrainingStep(total, o);
  cv::Mat sample;
  int64_t g = 0;
  for (const cv::Mat& d : descriptors) {
    if (d.empty()) continue;
    for (int r = 0; r < d.rows; ++r, ++g)
      if (g % step == 0) sample.push_back(d.row(r));
  }
  return TrainOnSample(sample, o, seed);
}

BowVocabulary BowVocabulary::TrainOnSample(const cv::Mat& sample, const VocabularyOptions& o, uint64_t seed) {
  o.Check();
  if (sample.rows < o.words)
    throw InputError("place_recognition", "only " + std::to_string(sample.rows) + " training descriptors, fewer than " +
                                              std::to_string(o.words) + " vocabulary words");
  BowVocabulary v;
  v.width_ = sample.cols;
  v.binary_ = sample.type() == CV_8U;
  const Eigen::MatrixXf x = DescriptorsAsFloat(sample);
  const int dim = static_cast<int>(x.cols());

  // k-means++ seeding.
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  Eigen::MatrixXf c(o.words, dim);
  c.row(0) = x.row(static_cast<Eigen::Index>(rng() % x.rows()));
  Eigen::VectorXf best = (x.rowwise() - c.row(0)).rowwise().squaredNorm();
  for (int k = 1; k < o.words; ++k) {
    const double sum = best.cast<double>().sum();
    Eigen::Index pick = 0;
    if (sum > 0) {
      const double u = std::uniform_real_distribution<double>(0.0, sum)(rng);
      double acc = 0;
      for (pick = 0; pick < x.rows() - 1; ++pick) {
        acc += best[pick];
        if (acc >= u) break;
      }
    } else {
      pick = static_cast<Eigen::Index>(rng() % x.rows());
    }
    c.row(k) = x.row(pick);
    best = best.cwiseMin((x.rowwise() - c.row(k)).rowwise().squaredNorm());
  }
  // Lloyd iterations; an empty cluster takes the point farthest from its centre.
  for (int it = 0; it < o.iterations; ++it) {
    std::vector<float> dist;
    const std::vector<int> a = Nearest(x, c, &dist);
    Eigen::MatrixXd sums = Eigen::MatrixXd::Zero(o.words, dim);
    std::vector<int> counts(o.words, 0);
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      sums.row(a[r]) += x.row(r).cast<double>();
      ++counts[a[r]];
    }
    for (int k = 0; k < o.words; ++k) {
      if (counts[k] > 0) {
        c.row(k) = (sums.row(k) / counts[k]).cast<float>();
      } else {
        const auto far = std::max_element(dist.begin(), dist.end()) - dist.begin();
        c.row(k) = x.row(far);
        dist[far] = 0;
      }
    }
  }
  v.centres_ = c;
  return v;
}

std::vector<int> BowVocabulary::Assign(const cv::Mat& desc) const {
  if (desc.empty()) return {};
  if (desc.cols != width_ || (desc.type() == CV_8U) != binary_)
    throw InputError("place_recognition", "descriptor width or kind differs from the vocabulary's");
  return Nearest(DescriptorsAsFloat(desc), centres_);
}

Eigen::VectorXf BowVocabulary::TermFrequencies(const cv::Mat& desc) const {
  Eigen::VectorXf tf = Eigen::VectorXf::Zero(words());
  const std::vector<int> a = Assign(desc);
  for (int w : a) tf[w] += 1.f;
  if (!a.empty()) tf /= static_cast<float>(a.size());
  return tf;
}

std::vector<Eigen::VectorXf> BowVocabulary::Describe(const std::vector<cv::Mat>& descriptors) const {
  std::vector<Eigen::VectorXf> tf;
  for (const cv::Mat& d : descriptors) tf.push_back(TermFrequencies(d));
  return WeightTermFrequencies(std::move(tf));
}

std::vector<Eigen::VectorXf> BowVocabulary::WeightTermFrequencies(std::vector<Eigen::VectorXf> tf) {
  if (tf.empty()) return tf;
  const int k = static_cast<int>(tf.front().size());
  Eigen::VectorXf df = Eigen::VectorXf::Zero(k);
  for (const Eigen::VectorXf& h : tf)
    for (int w = 0; w < k; ++w) df[w] += h[w] > 0 ? 1.f : 0.f;
  const float n = static_cast<float>(tf.size());
  Eigen::VectorXf idf(k);
  for (int w = 0; w < k; ++w) idf[w] = df[w] > 0 ? std::log((n + 1.f) / df[w]) : 0.f;
  for (auto& h : tf) {
    h = h.cwiseProduct(idf);
    const float norm = h.norm();
    if (norm > 0) h /= norm;
  }
  return tf;
}

void LoopIndexOptions::Check() const {
  if (!(cluster_similarity > 0 && cluster_similarity <= 1))
    throw ConfigError("must be in (0, 1], got " + std::to_string(cluster_similarity), "cluster_similarity");
  if (max_scored < 0) throw ConfigError("must be >= 0, got " + std::to_string(max_scored), "max_scored");
}

namespace {

// Descriptors grouped in session order; members ascending, the leader first.
struct Cluster {
  int leader = 0;
  bool zero_leader = false;  // a frame without descriptors: no angle, never pruned
  std::vector<int> members;
  std::vector<float> min_sim;  // prefix minimum of the members' cosine to the leader
};

std::vector<Cluster> ClusterInOrder(const std::vector<Eigen::VectorXf>& d, double join) {
  std::vector<Cluster> clusters;
  for (int i = 0; i < static_cast<int>(d.size()); ++i) {
    int best = -1;
    float best_sim = 0;
    if (d[i].squaredNorm() > 0)
      for (int k = 0; k < static_cast<int>(clusters.size()); ++k) {
        if (clusters[k].zero_leader) continue;
        const float s = d[i].dot(d[clusters[k].leader]);
        if (best < 0 || s > best_sim) best = k, best_sim = s;
      }
    if (best >= 0 && best_sim >= join) {
      Cluster& c = clusters[best];
      c.members.push_back(i);
      c.min_sim.push_back(std::min(c.min_sim.back(), best_sim));
    } else {
      clusters.push_back({i, d[i].squaredNorm() == 0, {i}, {1.f}});
    }
  }
  return clusters;
}

// cos of the smallest angle between q and a member: angle(q, leader) - largest angle(member, leader).
double SimilarityBound(float q_dot_leader, float min_member_sim) {
  const double a = std::acos(std::clamp(static_cast<double>(q_dot_leader), -1.0, 1.0));
  const double b = std::acos(std::clamp(static_cast<double>(min_member_sim), -1.0, 1.0));
  return a <= b ? 1.0 : std::cos(a - b);
}

}  // namespace

std::vector<LoopCandidate> RankLoopCandidates(const std::vector<Eigen::VectorXf>& d, const std::vector<int>& order,
                                              int min_separation, int top_k, double min_similarity,
                                              const LoopIndexOptions& index, LoopRankingStats* stats) {
  if (order.size() != d.size()) throw InputError("place_recognition", "order and descriptors differ in length");
  index.Check();
  const std::vector<Cluster> clusters = ClusterInOrder(d, index.cluster_similarity);
  // Pruning margin: the bound and the similarities are float sums, off by far less.
  constexpr double kMargin = 1e-4;
  const auto better = [](const std::pair<double, int>& a, const std::pair<double, int>& b) {
    return a.first > b.first || (a.first == b.first && a.second < b.second);
  };
  LoopRankingStats st;
  st.clusters = static_cast<int64_t>(clusters.size());
  std::vector<LoopCandidate> out;
  struct Visit {
    float leader_sim;
    int cluster;
    double bound, later_bound;
  };
  std::vector<Visit> visit;
  std::vector<std::pair<double, int>> best;
  int eligible_end = 0;  // the earlier positions far enough back form a prefix (order increases)
  for (int q = 0; q < static_cast<int>(d.size()); ++q) {
    while (eligible_end < q && order[q] - order[eligible_end] >= min_separation) ++eligible_end;
    ++st.queries;
    st.eligible += eligible_end;
    // Clusters by their leader's similarity (the likeliest places first, which is what the budget
    // spends on), each with its bound and the largest bound of it and the ones after it.
    visit.clear();
    for (int k = 0; k < static_cast<int>(clusters.size()); ++k) {
      const Cluster& c = clusters[k];
      if (c.leader >= eligible_end) break;  // clusters are created in session order
      const int n =
          static_cast<int>(std::lower_bound(c.members.begin(), c.members.end(), eligible_end) - c.members.begin());
      const float lead = c.zero_leader ? 0.f : d[q].dot(d[c.leader]);
      visit.push_back({lead, k, c.zero_leader ? 1.0 : SimilarityBound(lead, c.min_sim[n - 1]), 0.0});
    }
    std::sort(visit.begin(), visit.end(), [](const Visit& a, const Visit& b) {
      return a.leader_sim > b.leader_sim || (a.leader_sim == b.leader_sim && a.cluster < b.cluster);
    });
    for (int v = static_cast<int>(visit.size()) - 1; v >= 0; --v)
      visit[v].later_bound =
          std::max(visit[v].bound, v + 1 < static_cast<int>(visit.size()) ? visit[v + 1].later_bound : 0.0);
    best.clear();
    int64_t scored = 0;
    bool limited = false;
    for (const Visit& v : visit) {
      const double threshold =
          static_cast<int>(best.size()) == top_k ? std::max(min_similarity, best.back().first) : min_similarity;
      if (v.later_bound + kMargin < threshold) break;  // no member of this or any later cluster can enter
      if (v.bound + kMargin < threshold) continue;     // nor of this one
      for (int m : clusters[v.cluster].members) {
        if (m >= eligible_end) break;
        if (index.max_scored > 0 && scored == index.max_scored) {
          limited = true;
          break;
        }
        const std::pair<double, int> s{d[q].dot(d[m]), m};
        ++scored;
        if (static_cast<int>(best.size()) < top_k || better(s, best.back())) {
          best.insert(std::upper_bound(best.begin(), best.end(), s, better), s);
          if (static_cast<int>(best.size()) > top_k) best.pop_back();
        }
      }
      if (limited) break;
    }
    st.scored += scored;
    st.budget_limited += limited;
    for (int r = 0; r < static_cast<int>(best.size()); ++r) {
      if (best[r].first < min_similarity) break;
      out.push_back({q, best[r].second, r + 1, best[r].first});
    }
  }
  if (stats) *stats = st;
  return out;
}

}  // namespace recon
