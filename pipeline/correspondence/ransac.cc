#include "pipeline/correspondence/ransac.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/correspondence/ransac_options.h"

namespace recon {
namespace {

using Points = std::vector<Eigen::Vector3d>;

inline int UniformIndex(std::mt19937_64& rng, int n) {
  return static_cast<int>((static_cast<unsigned __int128>(rng()) * static_cast<unsigned>(n)) >> 64);
}

// k distinct indices in [0, n), k <= n (rejection; k is 3 or 4).
void SampleDistinct(std::mt19937_64& rng, int n, int k, int* out) {
  for (int a = 0; a < k; ++a) {
    int v;
    bool dup;
    do {
      v = UniformIndex(rng, n);
      dup = false;
      for (int b = 0; b < a; ++b) dup |= out[b] == v;
    } while (dup);
    out[a] = v;
  }
}

bool WellSpread(const Points& src, const int* idx, int k, double min_spread2) {
  for (int a = 0; a < k; ++a)
    for (int b = a + 1; b < k; ++b)
      if ((src[idx[a]] - src[idx[b]]).squaredNorm() < min_spread2) return false;
  return true;
}

// Least-squares rigid fit of a minimal sample (3 or 4 correspondences) without the general SVD:
// Horn's quaternion form, its largest eigenvalue by Newton's method on the characteristic
// quartic from the upper bound (G_s + G_t) / 2 (QCP, Theobald 2005), the eigenvector from the
// cofactors of N - lambda I. Same optimum as FitRigid (rigid_fit.h) up to rounding; false when
// either side is (nearly) collinear or the eigenvector is ill-conditioned (the caller then uses
// FitRigid, which decides degeneracy).
bool FastFitSample(const Points& src, const Points& tgt, const int* idx, int k, Rigid3d* out) {
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (int a = 0; a < k; ++a) {
    ms += src[idx[a]];
    mt += tgt[idx[a]];
  }
  ms /= k;
  mt /= k;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();  // S(r, c) = sum s'_r t'_c
  double gs = 0, gt = 0;
  Eigen::Vector3d ds[4], dt[4];
  for (int a = 0; a < k; ++a) {
    ds[a] = src[idx[a]] - ms;
    dt[a] = tgt[idx[a]] - mt;
    S += ds[a] * dt[a].transpose();
    gs += ds[a].squaredNorm();
    gt += dt[a].squaredNorm();
  }
  // Collinear or coincident on either side: rotation about the line undetermined.
  double cs = 0, ct = 0;
  for (int a = 0; a < k; ++a)
    for (int b = a + 1; b < k; ++b) {
      cs = std::max(cs, ds[a].cross(ds[b]).squaredNorm());
      ct = std::max(ct, dt[a].cross(dt[b]).squaredNorm());
    }
  if (!(cs > 1e-12 * gs * gs) || !(ct > 1e-12 * gt * gt)) return false;
  const double sxx = S(0, 0), sxy = S(0, 1), sxz = S(0, 2), syx = S(1, 0), syy = S(1, 1), syz = S(1, 2), szx = S(2, 0),
               szy = S(2, 1), szz = S(2, 2);
  Eigen::Matrix4d N;
  N << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,   //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,  //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;
  // det(N - l I) = l^4 + c2 l^2 + c1 l + c0 (trace N = 0).
  const double c2 = -2.0 * S.squaredNorm();
  const double c1 = -8.0 * S.determinant();
  const double c0 = N.determinant();
  double l = 0.5 * (gs + gt);
  for (int it = 0; it < 50; ++it) {
    const double l2 = l * l;
    const double f = (l2 + c2) * l2 + c1 * l + c0;
    const double df = 4.0 * l2 * l + 2.0 * c2 * l + c1;
    if (!(df != 0)) break;
    const double step = f / df;
    l -= step;
    if (std::abs(step) <= 1e-15 * std::abs(l)) break;
  }
  const Eigen::Matrix4d A = N - l * Eigen::Matrix4d::Identity();
  // Null vector of A (rank 3): cofactors of the row triple with the largest result.
  Eigen::Vector4d q = Eigen::Vector4d::Zero();
  for (int skip = 0; skip < 4; ++skip) {
    Eigen::Matrix<double, 3, 4> m;
    for (int r = 0, o = 0; r < 4; ++r)
      if (r != skip) m.row(o++) = A.row(r);
    Eigen::Vector4d v;
    for (int c = 0; c < 4; ++c) {
      Eigen::Matrix3d minor;
      for (int cc = 0, o = 0; cc < 4; ++cc)
        if (cc != c) minor.col(o++) = m.col(cc);
      v[c] = ((c % 2) ? -1.0 : 1.0) * minor.determinant();
    }
    if (v.squaredNorm() > q.squaredNorm()) q = v;
  }
  const double qn = q.norm();
  const double scale = std::max(gs, gt);
  if (!(qn > 1e-10 * scale * scale * scale)) return false;
  q /= qn;
  const Eigen::Quaterniond rot(q[0], q[1], q[2], q[3]);
  out->rotation = rot.normalized();
  out->translation = mt - out->rotation * ms;
  return true;
}

}  // namespace

bool FitMinimalSample(const Points& src, const Points& tgt, const int* idx, int k, Rigid3d* out) {
  RECON_CHECK(k == 3 || k == 4);
  if (FastFitSample(src, tgt, idx, k, out)) return true;
  // Near-degenerate samples: the general SVD path decides (and rejects the degenerate ones).
  Points s(k), t(k);
  for (int a = 0; a < k; ++a) {
    s[a] = src[idx[a]];
    t[a] = tgt[idx[a]];
  }
  const RigidFitResult r = FitRigid(s, t);
  if (!r.ok()) return false;
  *out = r.target_from_source;
  return true;
}

namespace {

// Least-squares fit on the correspondences idx; weights (per correspondence, indexed like src)
// empty = unweighted.
bool FitIndices(const Points& src, const Points& tgt, const std::vector<int>& idx, const std::vector<double>& weights,
                RigidFitResult* out) {
  if (idx.size() < 3) return false;
  Points s, t;
  std::vector<double> w;
  s.reserve(idx.size());
  t.reserve(idx.size());
  if (!weights.empty()) w.reserve(idx.size());
  for (int i : idx) {
    s.push_back(src[i]);
    t.push_back(tgt[i]);
    if (!weights.empty()) w.push_back(weights[i]);
  }
  *out = FitRigid(s, t, w);
  return out->ok();
}

// Float structure-of-arrays copy of the correspondences for the hot residual loops (vectorised;
// float resolves 1e-6 m at 10 m, far below any gate). Fits stay in double (FitRigid).
struct Packed {
  std::vector<float> sx, sy, sz, tx, ty, tz;
  Packed(const Points& src, const Points& tgt) {
    const size_t n = src.size();
    for (auto* v : {&sx, &sy, &sz, &tx, &ty, &tz}) v->resize(n);
    for (size_t i = 0; i < n; ++i) {
      sx[i] = static_cast<float>(src[i].x()), sy[i] = static_cast<float>(src[i].y()),
      sz[i] = static_cast<float>(src[i].z());
      tx[i] = static_cast<float>(tgt[i].x()), ty[i] = static_cast<float>(tgt[i].y()),
      tz[i] = static_cast<float>(tgt[i].z());
    }
  }
  size_t size() const { return sx.size(); }
};

// Squared residuals |t_i - (R s_i + t)|^2 into r2 (float).
void SquaredResiduals(const Packed& p, const Rigid3d& T, std::vector<float>* r2) {
  const Eigen::Matrix3f R = T.R().cast<float>();
  const Eigen::Vector3f t = T.translation.cast<float>();
  const size_t n = p.size();
  r2->resize(n);
  const float r00 = R(0, 0), r01 = R(0, 1), r02 = R(0, 2), r10 = R(1, 0), r11 = R(1, 1), r12 = R(1, 2), r20 = R(2, 0),
              r21 = R(2, 1), r22 = R(2, 2), t0 = t.x(), t1 = t.y(), t2 = t.z();
  const float *sx = p.sx.data(), *sy = p.sy.data(), *sz = p.sz.data();
  const float *tx = p.tx.data(), *ty = p.ty.data(), *tz = p.tz.data();
  float* out = r2->data();
  for (size_t i = 0; i < n; ++i) {
    const float ex = tx[i] - (r00 * sx[i] + r01 * sy[i] + r02 * sz[i] + t0);
    const float ey = ty[i] - (r10 * sx[i] + r11 * sy[i] + r12 * sz[i] + t1);
    const float ez = tz[i] - (r20 * sx[i] + r21 * sy[i] + r22 * sz[i] + t2);
    out[i] = ex * ex + ey * ey + ez * ez;
  }
}

// Number of residuals within sqrt(thr2); indices when `inliers` is given.
int CountInliers(const Packed& p, const Rigid3d& T, double thr2, std::vector<int>* inliers) {
  thread_local std::vector<float> r2;
  SquaredResiduals(p, T, &r2);
  const float t2 = static_cast<float>(thr2);
  int count = 0;
  for (size_t i = 0; i < r2.size(); ++i) count += r2[i] <= t2;
  if (inliers) {
    inliers->clear();
    inliers->reserve(count);
    for (size_t i = 0; i < r2.size(); ++i)
      if (r2[i] <= t2) inliers->push_back(static_cast<int>(i));
  }
  return count;
}

using Feature = Eigen::Matrix<double, 6, 1>;

Feature TransformFeature(const Rigid3d& T, double rot_scale) {
  const Eigen::AngleAxisd aa(T.rotation);
  Feature f;
  f.head<3>() = T.translation;
  f.tail<3>() = aa.angle() * aa.axis() * rot_scale;
  return f;
}

// Two-means over the features of `members` (indices into feats); returns the larger cluster
// (ties: the first, the one seeded at the medoid). Empty when the members cannot be split.
std::vector<int> LargerOfTwoMeans(const std::vector<Feature>& feats, const std::vector<int>& members) {
  const int m = static_cast<int>(members.size());
  // First centre: the candidate nearest the coordinate-wise median (ties: first); O(m log m).
  Feature med;
  std::vector<double> col(m);
  for (int d = 0; d < 6; ++d) {
    for (int a = 0; a < m; ++a) col[a] = feats[members[a]][d];
    std::nth_element(col.begin(), col.begin() + m / 2, col.end());
    med[d] = col[m / 2];
  }
  int medoid = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (int a = 0; a < m; ++a) {
    const double d = (feats[members[a]] - med).squaredNorm();
    if (d < best_d) {
      best_d = d;
      medoid = a;
    }
  }
  int far = -1;
  double far_d = 0;
  for (int a = 0; a < m; ++a) {
    const double d = (feats[members[a]] - feats[members[medoid]]).squaredNorm();
    if (d > far_d) {
      far_d = d;
      far = a;
    }
  }
  if (far < 0) return {};  // all identical
  Feature c[2] = {feats[members[medoid]], feats[members[far]]};
  std::vector<int> label(m, -1);
  for (int iter = 0; iter < 100; ++iter) {
    bool changed = false;
    for (int a = 0; a < m; ++a) {
      const Feature& f = feats[members[a]];
      const int l = (f - c[1]).squaredNorm() < (f - c[0]).squaredNorm() ? 1 : 0;
      changed |= l != label[a];
      label[a] = l;
    }
    if (!changed) break;
    Feature sum[2] = {Feature::Zero(), Feature::Zero()};
    int cnt[2] = {0, 0};
    for (int a = 0; a < m; ++a) {
      sum[label[a]] += feats[members[a]];
      ++cnt[label[a]];
    }
    if (cnt[0] == 0 || cnt[1] == 0) return {};
    c[0] = sum[0] / cnt[0];
    c[1] = sum[1] / cnt[1];
  }
  const int n1 = static_cast<int>(std::count(label.begin(), label.end(), 1));
  const int keep = n1 > m - n1 ? 1 : 0;
  std::vector<int> out;
  for (int a = 0; a < m; ++a)
    if (label[a] == keep) out.push_back(members[a]);
  return out;
}

double MedianOf(std::vector<double> v) {
  const size_t n = v.size();
  if (n == 0) return 0.0;
  std::nth_element(v.begin(), v.begin() + n / 2, v.end());
  return v[n / 2];
}

// Noise scale s_i of each correspondence (header).
std::vector<double> NoiseScales(const Points& src, const Points& tgt, ResidualScale mode) {
  std::vector<double> s(src.size(), 1.0);
  if (mode == ResidualScale::kDepthSquared) {
    for (size_t i = 0; i < src.size(); ++i) {
      const double z = std::max(0.1, 0.5 * (src[i].z() + tgt[i].z()));
      s[i] = z * z;
    }
  }
  return s;
}

// Residuals r_i of every correspondence under T, m.
void Residuals(const Packed& p, const Rigid3d& T, std::vector<double>* r) {
  thread_local std::vector<float> r2;
  SquaredResiduals(p, T, &r2);
  r->resize(r2.size());
  for (size_t i = 0; i < r2.size(); ++i) (*r)[i] = std::sqrt(static_cast<double>(r2[i]));
}

// m = median of r_i / s_i over `set`.
double NormalisedMedian(const std::vector<double>& r, const std::vector<double>& scale, const std::vector<int>& set) {
  std::vector<double> e;
  e.reserve(set.size());
  for (int i : set) e.push_back(r[i] / scale[i]);
  return MedianOf(std::move(e));
}

// Indices passing the tight gate r_i <= min(thr, max(min_thr, factor * m * s_i)).
void TightGate(const std::vector<double>& r, const std::vector<double>& scale, double m, double factor,
               const RansacOptions& opts, std::vector<int>* out) {
  out->clear();
  for (size_t i = 0; i < r.size(); ++i) {
    const double gate = std::min(opts.inlier_threshold_m, std::max(opts.refine_min_threshold_m, factor * m * scale[i]));
    if (r[i] <= gate) out->push_back(static_cast<int>(i));
  }
}

// Final refit and kept set (header): false when no fit could be made from the inliers of T.
bool Refine(const Points& src, const Points& tgt, const Packed& packed, const RansacOptions& opts, Rigid3d* T,
            RansacResult* res) {
  const double thr2 = opts.inlier_threshold_m * opts.inlier_threshold_m;
  std::vector<int> set;
  CountInliers(packed, *T, thr2, &set);
  const std::vector<double> scale = NoiseScales(src, tgt, opts.residual_scale);
  // Weighted refits: weight 1 / s_i^2, the inverse noise variance (header).
  std::vector<double> weights;
  if (opts.weighted_refit && opts.residual_scale != ResidualScale::kNone) {
    weights.resize(scale.size());
    for (size_t i = 0; i < scale.size(); ++i) weights[i] = 1.0 / (scale[i] * scale[i]);
  }
  RigidFitResult fit;
  if (!FitIndices(src, tgt, set, weights, &fit)) return false;
  *T = fit.target_from_source;
  double mse = fit.mse;
  std::vector<double> r;
  Residuals(packed, *T, &r);
  if (opts.refine) {
    std::vector<int> next;
    for (int it = 0; it < opts.refine_iterations; ++it) {
      TightGate(r, scale, NormalisedMedian(r, scale, set), opts.refine_sigma_factor, opts, &next);
      if (next == set || next.size() < 3) break;
      RigidFitResult f2;
      if (!FitIndices(src, tgt, next, weights, &f2)) break;
      ++res->refine_iterations;
      *T = f2.target_from_source;
      mse = f2.mse;
      set.swap(next);
      Residuals(packed, *T, &r);
    }
  }
  res->refit_points = static_cast<int>(set.size());
  res->rmse_m = std::sqrt(mse);
  res->residual_scale = NormalisedMedian(r, scale, set);
  if (opts.kept_sigma_factor > 0)
    TightGate(r, scale, res->residual_scale, opts.kept_sigma_factor, opts, &res->inliers);
  else
    CountInliers(packed, *T, thr2, &res->inliers);
  if (opts.kept_max_residual_m > 0) {
    std::vector<int>& in = res->inliers;
    in.erase(std::remove_if(in.begin(), in.end(), [&](int i) { return r[i] > opts.kept_max_residual_m; }), in.end());
  }
  return true;
}

}  // namespace

const char* ToString(ResidualScale r) { return r == ResidualScale::kNone ? "none" : "depth_squared"; }

const char* ToString(RansacMethod m) { return m == RansacMethod::kPaperGoodsac ? "paper_goodsac" : "adaptive"; }

void RansacOptions::Check() const {
  CheckLimits(*this);
  Require(max_iterations >= min_iterations, "max_iterations", fmt::format(">= min_iterations ({})", min_iterations),
          max_iterations);
}

int PaperRansacIterations(double p_good, double p_fail, int sample_size) {
  RECON_CHECK(p_good > 0 && p_good < 1 && p_fail > 0 && p_fail < 1 && sample_size >= 1);
  const double l = std::log(p_fail) / std::log(1.0 - std::pow(p_good, sample_size));
  return std::max(1, static_cast<int>(std::ceil(l)));
}

namespace {

// Sampling constants of one estimate: squared inlier threshold and squared minimum spread.
struct SampleGates {
  double thr2, spread2;
};

// The paper's fixed L iterations of 4-point samples; the best-scoring transform, false if no
// sample could be fitted.
bool BestOfPaperSamples(const Points& src, const Points& tgt, const Packed& packed, const RansacOptions& opts,
                        double thr2, std::mt19937_64& rng, RansacResult* res, Rigid3d* best_T) {
  const int n = static_cast<int>(src.size());
  int best_count = -1;
  const int L = PaperRansacIterations(opts.p_good, opts.p_fail, 4);
  int idx[4];
  for (int k = 0; k < L; ++k) {
    ++res->iterations;
    SampleDistinct(rng, n, 4, idx);
    Rigid3d T;
    if (!FitMinimalSample(src, tgt, idx, 4, &T)) continue;
    const int c = CountInliers(packed, T, thr2, nullptr);
    if (c > best_count) {
      best_count = c;
      *best_T = T;
    }
  }
  return best_count >= 0;
}

// GOODSAC candidates: transforms fitted to well-spread 4-point samples of the inlier set.
std::vector<Rigid3d> GoodsacCandidates(const Points& src, const Points& tgt, const std::vector<int>& best_inliers,
                                       const RansacOptions& opts, double spread2, std::mt19937_64& rng) {
  const int m = static_cast<int>(best_inliers.size());
  std::vector<Rigid3d> cands;
  if (m >= 4) {
    for (int c = 0; c < opts.goodsac_candidates; ++c) {
      int q[4], g[4];
      bool found = false;
      for (int attempt = 0; attempt < 10 && !found; ++attempt) {
        SampleDistinct(rng, m, 4, q);
        for (int a = 0; a < 4; ++a) g[a] = best_inliers[q[a]];
        found = WellSpread(src, g, 4, spread2);
      }
      Rigid3d T;
      if (found && FitMinimalSample(src, tgt, g, 4, &T)) cands.push_back(T);
    }
  }
  return cands;
}

// Halves the (non-empty) candidate set by 2-means until fewer than goodsac_max_kept remain and
// returns the kept cluster's representative: the candidate nearest its centroid (ties: first;
// `fallback` when no distance is finite).
Rigid3d ReduceCandidates(const std::vector<Rigid3d>& cands, const RansacOptions& opts, const Rigid3d& fallback,
                         RansacResult* res) {
  std::vector<Feature> feats;
  feats.reserve(cands.size());
  for (const Rigid3d& T : cands) feats.push_back(TransformFeature(T, opts.kmeans_rotation_scale_m));
  std::vector<int> members(cands.size());
  for (size_t i = 0; i < members.size(); ++i) members[i] = static_cast<int>(i);
  while (static_cast<int>(members.size()) >= opts.goodsac_max_kept) {
    std::vector<int> bigger = LargerOfTwoMeans(feats, members);
    if (bigger.empty() || bigger.size() == members.size()) break;
    members.swap(bigger);
  }
  res->candidates_kept = static_cast<int>(members.size());
  Feature centroid = Feature::Zero();
  for (int i : members) centroid += feats[i];
  centroid /= static_cast<double>(members.size());
  Rigid3d best_T = fallback;
  double best_d = std::numeric_limits<double>::infinity();
  for (int i : members) {
    const double d = (feats[i] - centroid).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best_T = cands[i];
    }
  }
  return best_T;
}

// kPaperGoodsac hypothesis: best of L samples, then the GOODSAC candidates' representative.
bool PaperGoodsacHypothesis(const Points& src, const Points& tgt, const Packed& packed, const RansacOptions& opts,
                            const SampleGates& gates, std::mt19937_64& rng, RansacResult* res, Rigid3d* best_T) {
  if (!BestOfPaperSamples(src, tgt, packed, opts, gates.thr2, rng, res, best_T)) return false;
  std::vector<int> best_inliers;
  CountInliers(packed, *best_T, gates.thr2, &best_inliers);
  const std::vector<Rigid3d> cands = GoodsacCandidates(src, tgt, best_inliers, opts, gates.spread2, rng);
  res->candidates = static_cast<int>(cands.size());
  if (!cands.empty()) *best_T = ReduceCandidates(cands, opts, *best_T, res);
  return true;
}

// kAdaptive hypothesis: 3-point samples until the confidence-based iteration count is reached.
bool AdaptiveHypothesis(const Points& src, const Points& tgt, const Packed& packed, const RansacOptions& opts,
                        const SampleGates& gates, std::mt19937_64& rng, RansacResult* res, Rigid3d* best_T) {
  const int n = static_cast<int>(src.size());
  int best_count = -1;
  int idx[3];
  long needed = opts.max_iterations;
  while (res->iterations < opts.min_iterations || (res->iterations < needed && res->iterations < opts.max_iterations)) {
    ++res->iterations;
    SampleDistinct(rng, n, 3, idx);
    if (!WellSpread(src, idx, 3, gates.spread2)) continue;
    Rigid3d T;
    if (!FitMinimalSample(src, tgt, idx, 3, &T)) continue;
    const int c = CountInliers(packed, T, gates.thr2, nullptr);
    if (c > best_count) {
      best_count = c;
      *best_T = T;
      const double w3 = std::pow(double(c) / n, 3);
      needed = w3 >= 1.0 ? 0 : static_cast<long>(std::ceil(std::log(1.0 - opts.confidence) / std::log(1.0 - w3)));
    }
  }
  return best_count >= 0;
}

}  // namespace

RansacResult EstimateRigidRansac(const Points& src, const Points& tgt, const RansacOptions& opts, uint64_t seed) {
  RECON_CHECK(src.size() == tgt.size());
  RansacResult res;
  const int n = static_cast<int>(src.size());
  const SampleGates gates{opts.inlier_threshold_m * opts.inlier_threshold_m,
                          opts.goodsac_min_spread_m * opts.goodsac_min_spread_m};
  std::mt19937_64 rng(seed);
  const Packed packed(src, tgt);
  Rigid3d best_T;
  if (opts.method == RansacMethod::kPaperGoodsac) {
    if (n < 4) return res;
    if (!PaperGoodsacHypothesis(src, tgt, packed, opts, gates, rng, &res, &best_T)) return res;
  } else {
    if (n < 3) return res;
    if (!AdaptiveHypothesis(src, tgt, packed, opts, gates, rng, &res, &best_T)) return res;
  }

  Rigid3d T = best_T;
  if (!Refine(src, tgt, packed, opts, &T, &res)) return res;
  res.ok = true;
  res.target_from_source = T;
  return res;
}

FilterStats RansacFilter(const RansacOptions& opts, uint64_t seed, CorrespondenceSet* set, RansacResult* result) {
  FilterStats st;
  st.iterations = 1;
  const std::vector<int> kept = set->KeptIndices();
  st.input = static_cast<int>(kept.size());
  Points s, t;
  s.reserve(kept.size());
  t.reserve(kept.size());
  for (int i : kept) {
    s.push_back(set->point_s[i]);
    t.push_back(set->point_t[i]);
  }
  RansacResult local;
  RansacResult& r = result ? *result : local;
  r = EstimateRigidRansac(s, t, opts, seed);
  st.iterations = r.iterations;
  if (!r.ok) return st;
  std::vector<char> in(kept.size(), 0);
  for (int i : r.inliers) in[i] = 1;
  for (size_t a = 0; a < kept.size(); ++a) {
    if (!in[a]) {
      set->reason[kept[a]] = RejectReason::kRansac;
      ++st.rejected;
    }
  }
  // Report inliers as indices into the set, not into the kept subset.
  for (int& i : r.inliers) i = kept[i];
  return st;
}

}  // namespace recon
