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

BowVocabulary BowVocabulary::Train(const std::vector<cv::Mat>& descriptors, const VocabularyOptions& o, uint64_t seed) {
  o.Check();
  BowVocabulary v;
  int64_t total = 0;
  for (const cv::Mat& d : descriptors) {
    if (d.empty()) continue;
    if (v.width_ == 0) {
      v.width_ = d.cols;
      v.binary_ = d.type() == CV_8U;
    }
    if (d.cols != v.width_ || (d.type() == CV_8U) != v.binary_)
      throw InputError("place_recognition", "keyframe descriptors differ in width or kind");
    total += d.rows;
  }
  if (total < o.words)
    throw InputError("place_recognition", "only " + std::to_string(total) +
                                              " descriptors in the keyframes, fewer than " + std::to_string(o.words) +
                                              " vocabulary words");
  const int64_t step = std::max<int64_t>(1, (total + o.max_training_descriptors - 1) / o.max_training_descriptors);
  const int dim = v.binary_ ? v.width_ * 8 : v.width_;
  std::vector<Eigen::VectorXf> rows;
  int64_t g = 0;
  for (const cv::Mat& d : descriptors) {
    if (d.empty()) continue;
    const Eigen::MatrixXf f = DescriptorsAsFloat(d);
    for (int r = 0; r < f.rows(); ++r, ++g)
      if (g % step == 0) rows.push_back(f.row(r).transpose());
  }
  Eigen::MatrixXf x(rows.size(), dim);
  for (size_t r = 0; r < rows.size(); ++r) x.row(r) = rows[r].transpose();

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

std::vector<Eigen::VectorXf> BowVocabulary::Describe(const std::vector<cv::Mat>& descriptors) const {
  const int k = words();
  std::vector<Eigen::VectorXf> tf(descriptors.size(), Eigen::VectorXf::Zero(k));
  Eigen::VectorXf df = Eigen::VectorXf::Zero(k);
  for (size_t f = 0; f < descriptors.size(); ++f) {
    const std::vector<int> a = Assign(descriptors[f]);
    for (int w : a) tf[f][w] += 1.f;
    if (!a.empty()) tf[f] /= static_cast<float>(a.size());
    for (int w = 0; w < k; ++w) df[w] += tf[f][w] > 0 ? 1.f : 0.f;
  }
  const float n = static_cast<float>(descriptors.size());
  Eigen::VectorXf idf(k);
  for (int w = 0; w < k; ++w) idf[w] = df[w] > 0 ? std::log((n + 1.f) / df[w]) : 0.f;
  for (auto& h : tf) {
    h = h.cwiseProduct(idf);
    const float norm = h.norm();
    if (norm > 0) h /= norm;
  }
  return tf;
}

std::vector<LoopCandidate> RankLoopCandidates(const std::vector<Eigen::VectorXf>& d, const std::vector<int>& order,
                                              int min_separation, int top_k, double min_similarity) {
  if (order.size() != d.size()) throw InputError("place_recognition", "order and descriptors differ in length");
  std::vector<LoopCandidate> out;
  for (int q = 0; q < static_cast<int>(d.size()); ++q) {
    std::vector<std::pair<double, int>> sims;
    for (int c = 0; c < q && order[q] - order[c] >= min_separation; ++c) sims.push_back({d[q].dot(d[c]), c});
    // Only the first top_k are needed: a partial sort (ties: earlier first, as a stable sort of
    // the candidates in session order gives) instead of sorting all earlier keyframes.
    const size_t k = std::min(sims.size(), static_cast<size_t>(top_k));
    std::partial_sort(sims.begin(), sims.begin() + k, sims.end(), [](const auto& a, const auto& b) {
      return a.first > b.first || (a.first == b.first && a.second < b.second);
    });
    for (int r = 0; r < static_cast<int>(k); ++r) {
      if (sims[r].first < min_similarity) break;
      out.push_back({q, sims[r].second, r + 1, sims[r].first});
    }
  }
  return out;
}

}  // namespace recon
