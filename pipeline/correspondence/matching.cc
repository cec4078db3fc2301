#include "pipeline/correspondence/matching.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#if defined(__AVX2__)
#include <immintrin.h>
#endif
#include <limits>
#include <map>
#include <opencv2/core/hal/hal.hpp>
#include <opencv2/flann.hpp>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/correspondence/matching_options.h"

namespace recon {
namespace {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr float kInf = std::numeric_limits<float>::infinity();

// Per query: best and second-best candidate (global indices) and their distance keys (squared L2
// for float descriptors, Hamming bits for binary ones: both order like the distance).
struct Nearest2 {
  int best = -1;
  float d_best = kInf, d_second = kInf;
  void Offer(int idx, float d) {
    // Strict comparisons with candidates offered in ascending index order: ties keep the lower index.
    if (d < d_best) {
      d_second = d_best;
      d_best = d;
      best = idx;
    } else if (d < d_second) {
      d_second = d;
    }
  }
};

struct Nearest1 {
  int best = -1;
  float d_best = kInf;
  void Offer(int idx, float d) {
    if (d < d_best) {
      d_best = d;
      best = idx;
    }
  }
};

RowMatrixXf GatherFloat(const cv::Mat& desc, const std::vector<int>& rows) {
  RowMatrixXf m(rows.size(), desc.cols);
  for (size_t i = 0; i < rows.size(); ++i) {
    const float* p = desc.ptr<float>(rows[i]);
    std::copy(p, p + desc.cols, m.row(i).data());
  }
  return m;
}

// Best and second-best of one row of distance keys d[0 .. n - 1] (candidate c = global index
// idx[c], ascending), as Nearest2::Offer would leave them offered in order: the best is the lowest
// index among equal minima, the second the second smallest value (equal to the best on a tie).
// Eight lanes keep their own (best, second, index) over the columns c = lane (mod 8); merging them
// and Offer-ing the tail in order gives the same result as the sequential scan.
void OfferRow(const float* d, int n, const int* idx, Nearest2* f) {
  int c = 0;
#if defined(__AVX2__)
  if (n >= 16) {
    __m256 b1 = _mm256_set1_ps(kInf), b2 = b1;
    __m256i bi = _mm256_set1_epi32(-1), ci = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i eight = _mm256_set1_epi32(8);
    for (; c + 8 <= n; c += 8, ci = _mm256_add_epi32(ci, eight)) {
      const __m256 x = _mm256_loadu_ps(d + c);
      const __m256 lt = _mm256_cmp_ps(x, b1, _CMP_LT_OQ);
      b2 = _mm256_blendv_ps(_mm256_min_ps(b2, x), b1, lt);  // x < best: the old best is second
      b1 = _mm256_blendv_ps(b1, x, lt);
      bi = _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(bi), _mm256_castsi256_ps(ci), lt));
    }
    alignas(32) float l1[8], l2[8];
    alignas(32) int li[8];
    _mm256_store_ps(l1, b1);
    _mm256_store_ps(l2, b2);
    _mm256_store_si256(reinterpret_cast<__m256i*>(li), bi);
    int w = -1;  // the lane holding the best: smallest value, then lowest column
    for (int l = 0; l < 8; ++l)
      if (li[l] >= 0 && (w < 0 || l1[l] < l1[w] || (l1[l] == l1[w] && li[l] < li[w]))) w = l;
    if (w >= 0) {
      float second = kInf;
      for (int l = 0; l < 8; ++l) {
        second = std::min(second, l2[l]);
        if (l != w) second = std::min(second, l1[l]);
      }
      f->Offer(idx[li[w]], l1[w]);
      f->Offer(-1, second);  // >= the best just offered: can only become the second
    }
  }
#endif
  for (; c < n; ++c) f->Offer(idx[c], d[c]);
}

// Exact search over one gating group, float descriptors: |a-b|^2 = |a|^2 + |b|^2 - 2 a.b with the
// dot products from blocked matrix products (memory bounded by kBlock x |T|). Forward: each row's
// best two (OfferRow); reverse: each column's running best over the rows in ascending order
// (strict <: the lowest source index among equal minima), as offering every pair in order would.
void BruteFloat(const cv::Mat& desc_s, const cv::Mat& desc_t, const std::vector<int>& sg, const std::vector<int>& tg,
                std::vector<Nearest2>* fwd, std::vector<Nearest1>* rev) {
  const RowMatrixXf a = GatherFloat(desc_s, sg);
  const RowMatrixXf b = GatherFloat(desc_t, tg);
  const Eigen::VectorXf na = a.rowwise().squaredNorm();
  const Eigen::VectorXf nb = b.rowwise().squaredNorm();
  const int nt = static_cast<int>(tg.size());
  std::vector<float> d(nt), rev_d(nt, kInf);
  std::vector<int> rev_s(nt, -1);
  constexpr int kBlock = 256;
  RowMatrixXf dots;
  for (int r0 = 0; r0 < static_cast<int>(sg.size()); r0 += kBlock) {
    const int nr = std::min<int>(kBlock, static_cast<int>(sg.size()) - r0);
    dots.noalias() = a.middleRows(r0, nr) * b.transpose();
    for (int r = 0; r < nr; ++r) {
      const int s = sg[r0 + r];
      const float* row = dots.row(r).data();
      const float ns = na[r0 + r];
      for (int c = 0; c < nt; ++c) d[c] = std::max(0.f, ns + nb[c] - 2.f * row[c]);  // squared L2
      OfferRow(d.data(), nt, tg.data(), &(*fwd)[s]);
      for (int c = 0; c < nt; ++c) {
        const bool lt = d[c] < rev_d[c];
        rev_d[c] = lt ? d[c] : rev_d[c];
        rev_s[c] = lt ? s : rev_s[c];
      }
    }
  }
  for (int c = 0; c < nt; ++c)
    if (rev_s[c] >= 0) (*rev)[tg[c]].Offer(rev_s[c], rev_d[c]);
}

void BruteBinary(const cv::Mat& desc_s, const cv::Mat& desc_t, const std::vector<int>& sg, const std::vector<int>& tg,
                 std::vector<Nearest2>* fwd, std::vector<Nearest1>* rev) {
  const int n = desc_s.cols;
  for (int s : sg) {
    const uchar* ps = desc_s.ptr<uchar>(s);
    Nearest2& f = (*fwd)[s];
    for (int t : tg) {
      const float d = static_cast<float>(cv::hal::normHamming(ps, desc_t.ptr<uchar>(t), n));
      f.Offer(t, d);
      (*rev)[t].Offer(s, d);
    }
  }
}

// Restores the calling thread's OpenCV RNG (FLANN draws from cv::theRNG()) when leaving scope.
class ScopedOpenCvRng {
 public:
  explicit ScopedOpenCvRng(uint64_t seed) : saved_(cv::theRNG()) { cv::theRNG() = cv::RNG(seed); }
  ~ScopedOpenCvRng() { cv::theRNG() = saved_; }

 private:
  cv::RNG saved_;
};

cv::Mat GatherMat(const cv::Mat& desc, const std::vector<int>& rows) {
  cv::Mat m(static_cast<int>(rows.size()), desc.cols, desc.type());
  for (size_t i = 0; i < rows.size(); ++i) desc.row(rows[i]).copyTo(m.row(static_cast<int>(i)));
  return m;
}

// knn search of the rows qg of desc_q among the rows dg of desc_d; idx are positions in dg,
// dist squared L2.
void KdSearch(const cv::Mat& desc_q, const std::vector<int>& qg, const cv::Mat& desc_d, const std::vector<int>& dg,
              int knn, const MatchOptions& opts, cv::Mat* idx, cv::Mat* dist) {
  const cv::Mat data = GatherMat(desc_d, dg);  // must outlive the index (FLANN keeps a pointer)
  const cv::Mat query = GatherMat(desc_q, qg);
  ScopedOpenCvRng rng(opts.kdtree_seed);
  cv::flann::Index index(data, cv::flann::KDTreeIndexParams(opts.kdtree_trees), cvflann::FLANN_DIST_L2);
  index.knnSearch(query, *idx, *dist, knn, cv::flann::SearchParams(opts.kdtree_checks));
}

void KdTreeFloat(const cv::Mat& desc_s, const cv::Mat& desc_t, const std::vector<int>& sg, const std::vector<int>& tg,
                 const MatchOptions& opts, std::vector<Nearest2>* fwd, std::vector<Nearest1>* rev) {
  cv::Mat idx, dist;
  const int knn = std::min<int>(2, static_cast<int>(tg.size()));
  KdSearch(desc_s, sg, desc_t, tg, knn, opts, &idx, &dist);
  for (int q = 0; q < idx.rows; ++q) {
    Nearest2& f = (*fwd)[sg[q]];
    for (int k = 0; k < knn; ++k) {
      const int j = idx.at<int>(q, k);
      if (j < 0 || j >= static_cast<int>(tg.size())) continue;
      f.Offer(tg[j], std::max(0.f, dist.at<float>(q, k)));  // squared L2
    }
  }
  if (!opts.mutual) return;
  KdSearch(desc_t, tg, desc_s, sg, 1, opts, &idx, &dist);
  for (int q = 0; q < idx.rows; ++q) {
    const int j = idx.at<int>(q, 0);
    if (j < 0 || j >= static_cast<int>(sg.size())) continue;
    (*rev)[tg[q]].Offer(sg[j], std::max(0.f, dist.at<float>(q, 0)));
  }
}

float ExactDistance(const cv::Mat& desc_s, const cv::Mat& desc_t, int s, int t) {
  if (desc_s.depth() == CV_8U)
    return static_cast<float>(cv::hal::normHamming(desc_s.ptr<uchar>(s), desc_t.ptr<uchar>(t), desc_s.cols));
  const float* a = desc_s.ptr<float>(s);
  const float* b = desc_t.ptr<float>(t);
  double acc = 0;
  for (int k = 0; k < desc_s.cols; ++k) {
    const double d = double(a[k]) - double(b[k]);
    acc += d * d;
  }
  return static_cast<float>(std::sqrt(acc));
}

}  // namespace

const char* ToString(MatchMethod m) {
  switch (m) {
    case MatchMethod::kBruteForce:
      return "brute";
    case MatchMethod::kKdTree:
      return "kdtree";
  }
  return "unknown";
}

void MatchOptions::Check() const { CheckLimits(*this); }

std::vector<Match> MatchDescriptors(const cv::Mat& desc_s_in, const cv::Mat& desc_t_in,
                                    const std::vector<int8_t>& lap_s, const std::vector<int8_t>& lap_t,
                                    const MatchOptions& opts, MatchStats* stats) {
  MatchStats local;
  MatchStats& st = stats ? *stats : local;
  st = MatchStats{};
  st.queries = desc_s_in.rows;
  if (desc_s_in.rows == 0 || desc_t_in.rows == 0 || desc_s_in.empty() || desc_t_in.empty()) {
    st.no_candidate = st.queries;
    return {};
  }
  if (desc_s_in.type() != desc_t_in.type() || desc_s_in.cols != desc_t_in.cols)
    throw InputError("descriptors", "source and target descriptors differ in type or width (" +
                                        std::to_string(desc_s_in.cols) + " vs " + std::to_string(desc_t_in.cols) +
                                        " columns)");
  if (desc_s_in.type() != CV_32FC1 && desc_s_in.type() != CV_8UC1)
    throw InputError("descriptors", "descriptors must be CV_32FC1 or CV_8UC1");
  const bool gate = opts.use_laplacian && (!lap_s.empty() || !lap_t.empty());
  if (gate &&
      (lap_s.size() != static_cast<size_t>(desc_s_in.rows) || lap_t.size() != static_cast<size_t>(desc_t_in.rows)))
    throw InputError("descriptors", "Laplacian sign lists must be empty or have one entry per descriptor (got " +
                                        std::to_string(lap_s.size()) + " / " + std::to_string(desc_s_in.rows) +
                                        " and " + std::to_string(lap_t.size()) + " / " +
                                        std::to_string(desc_t_in.rows) + ")");
  const cv::Mat desc_s = desc_s_in.isContinuous() ? desc_s_in : desc_s_in.clone();
  const cv::Mat desc_t = desc_t_in.isContinuous() ? desc_t_in : desc_t_in.clone();
  const bool binary = desc_s.depth() == CV_8U;

  // Gating groups: one per sign value (a single group without gating); indices ascending.
  std::map<int, std::pair<std::vector<int>, std::vector<int>>> groups;
  for (int s = 0; s < desc_s.rows; ++s) groups[gate ? lap_s[s] : 0].first.push_back(s);
  for (int t = 0; t < desc_t.rows; ++t) groups[gate ? lap_t[t] : 0].second.push_back(t);

  std::vector<Nearest2> fwd(desc_s.rows);
  std::vector<Nearest1> rev(desc_t.rows);
  for (const auto& [sign, g] : groups) {
    const auto& [sg, tg] = g;
    if (sg.empty() || tg.empty()) continue;
    if (binary) {
      BruteBinary(desc_s, desc_t, sg, tg, &fwd, &rev);
    } else if (opts.method == MatchMethod::kKdTree && tg.size() >= 8 && sg.size() >= 8) {
      KdTreeFloat(desc_s, desc_t, sg, tg, opts, &fwd, &rev);
    } else {
      BruteFloat(desc_s, desc_t, sg, tg, &fwd, &rev);
    }
  }

  std::vector<Match> out;
  out.reserve(desc_s.rows);
  for (int s = 0; s < desc_s.rows; ++s) {
    const Nearest2& f = fwd[s];
    if (f.best < 0) {
      ++st.no_candidate;
      continue;
    }
    const float d_best = binary ? f.d_best : std::sqrt(f.d_best);
    const float d_second = binary ? f.d_second : std::sqrt(f.d_second);
    if (opts.max_distance > 0.f && d_best > opts.max_distance) {
      ++st.too_far;
      continue;
    }
    if (opts.ratio < 1.f && std::isfinite(d_second) && !(d_best < opts.ratio * d_second)) {
      ++st.ratio_rejected;
      continue;
    }
    if (opts.mutual && rev[f.best].best != s) {
      ++st.mutual_rejected;
      continue;
    }
    out.push_back({s, f.best, ExactDistance(desc_s, desc_t, s, f.best)});
  }
  st.kept = static_cast<int>(out.size());
  return out;
}

}  // namespace recon
