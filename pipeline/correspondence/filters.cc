#include "pipeline/correspondence/filters.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/correspondence/filters_options.h"
#include "pipeline/correspondence/knn.h"

namespace recon {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One pass of an iterative filter rejects the entries drop (indices into kept, the set's indices
// of the entries still in play) with reason why.
void Drop(const std::vector<int>& drop, const std::vector<int>& kept, RejectReason why, std::vector<char>* alive,
          int* alive_count, FilterStats* st, CorrespondenceSet* set) {
  for (int a : drop) {
    (*alive)[a] = 0;
    set->reason[kept[a]] = why;
  }
  st->rejected += static_cast<int>(drop.size());
  *alive_count -= static_cast<int>(drop.size());
}

void CheckSetSizes(const CorrespondenceSet& s) {
  RECON_CHECK(s.pixel_s.size() == s.size() && s.pixel_t.size() == s.size());
  RECON_CHECK(s.point_s.size() == s.size() && s.point_t.size() == s.size());
  RECON_CHECK(s.curvature_s.size() == s.size() && s.curvature_t.size() == s.size());
}

double Median(std::vector<double> v) {
  const size_t n = v.size();
  std::nth_element(v.begin(), v.begin() + n / 2, v.end());
  const double hi = v[n / 2];
  if (n % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + n / 2));
}

// The shared "centre and standard deviation" rule of the angle and distance filters (header).
// values[i] is the filter's value of entry i (only kept entries are read).
FilterStats CentreSpreadFilter(const std::vector<double>& values, double threshold, double std_factor,
                               CentreEstimate centre, int max_iterations, int min_pairs, RejectReason mark,
                               CorrespondenceSet* set) {
  FilterStats st;
  std::vector<int> kept = set->KeptIndices();
  st.input = static_cast<int>(kept.size());
  std::vector<double> v;
  while (st.iterations < max_iterations && static_cast<int>(kept.size()) >= min_pairs) {
    ++st.iterations;
    v.clear();
    for (int i : kept) v.push_back(values[i]);
    const double mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
    double var = 0;
    for (double x : v) var += (x - mean) * (x - mean);
    const double sigma = std::sqrt(var / v.size());
    const double c = centre == CentreEstimate::kMean ? mean : Median(v);
    const double limit = std::max(threshold, std_factor * sigma);
    std::vector<int> next;
    next.reserve(kept.size());
    for (int i : kept) {
      if (std::abs(values[i] - c) > limit) {
        set->reason[i] = mark;
        ++st.rejected;
      } else {
        next.push_back(i);
      }
    }
    if (next.size() == kept.size()) break;
    kept.swap(next);
  }
  return st;
}

bool Finite(const Eigen::Vector3d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

// Uniform index in [0, n) from a 64-bit draw (Lemire's multiply-shift; bias < n / 2^64).
inline int UniformIndex(std::mt19937_64& rng, int n) {
  return static_cast<int>((static_cast<unsigned __int128>(rng()) * static_cast<unsigned>(n)) >> 64);
}

}  // namespace

const char* ToString(RejectReason r) {
  switch (r) {
    case RejectReason::kKept:
      return "kept";
    case RejectReason::kRatio:
      return "ratio";
    case RejectReason::kMutual:
      return "mutual";
    case RejectReason::kAngle:
      return "angle";
    case RejectReason::kNoDepth:
      return "no_depth";
    case RejectReason::kDistance:
      return "distance";
    case RejectReason::kRigidDistance:
      return "rigid_distance";
    case RejectReason::kArea:
      return "area";
    case RejectReason::kCurvature:
      return "curvature";
    case RejectReason::kRansac:
      return "ransac";
  }
  return "unknown";
}

bool ParseRejectReason(const std::string& name, RejectReason* out) {
  for (int k = 0; k < kNumRejectReasons; ++k) {
    if (name == ToString(static_cast<RejectReason>(k))) {
      *out = static_cast<RejectReason>(k);
      return true;
    }
  }
  return false;
}

const char* ToString(CentreEstimate c) { return c == CentreEstimate::kMean ? "mean" : "median"; }

const char* ToString(TriangleSelection t) { return t == TriangleSelection::kRandom ? "random" : "nearest"; }

int CorrespondenceSet::NumKept() const {
  return static_cast<int>(std::count(reason.begin(), reason.end(), RejectReason::kKept));
}

std::vector<int> CorrespondenceSet::KeptIndices() const {
  std::vector<int> k;
  k.reserve(reason.size());
  for (size_t i = 0; i < reason.size(); ++i)
    if (reason[i] == RejectReason::kKept) k.push_back(static_cast<int>(i));
  return k;
}

CorrespondenceSet GatherCorrespondences(const std::vector<Match>& matches, const std::vector<Eigen::Vector2f>& pixels_s,
                                        const std::vector<Eigen::Vector2f>& pixels_t,
                                        const std::vector<Eigen::Vector3d>& points_s,
                                        const std::vector<Eigen::Vector3d>& points_t,
                                        const std::vector<float>& curvatures_s,
                                        const std::vector<float>& curvatures_t) {
  auto check_len = [](size_t len, size_t want, const char* what) {
    if (len != 0 && len != want)
      throw InputError("correspondences", std::string(what) + " has " + std::to_string(len) +
                                              " entries, expected 0 or " + std::to_string(want) +
                                              " (one per keypoint)");
  };
  check_len(points_s.size(), pixels_s.size(), "source points");
  check_len(points_t.size(), pixels_t.size(), "target points");
  check_len(curvatures_s.size(), pixels_s.size(), "source curvatures");
  check_len(curvatures_t.size(), pixels_t.size(), "target curvatures");
  CorrespondenceSet set;
  const size_t n = matches.size();
  set.pixel_s.resize(n);
  set.pixel_t.resize(n);
  set.point_s.assign(n, Eigen::Vector3d::Constant(kNaN));
  set.point_t.assign(n, Eigen::Vector3d::Constant(kNaN));
  set.curvature_s.assign(n, std::numeric_limits<float>::quiet_NaN());
  set.curvature_t.assign(n, std::numeric_limits<float>::quiet_NaN());
  set.reason.assign(n, RejectReason::kKept);
  for (size_t i = 0; i < n; ++i) {
    const int s = matches[i].s, t = matches[i].t;
    if (s < 0 || t < 0 || s >= static_cast<int>(pixels_s.size()) || t >= static_cast<int>(pixels_t.size()))
      throw InputError("correspondences", "match " + std::to_string(i) + " (" + std::to_string(s) + ", " +
                                              std::to_string(t) + ") is outside the keypoint lists (" +
                                              std::to_string(pixels_s.size()) + ", " + std::to_string(pixels_t.size()) +
                                              ")");
    set.pixel_s[i] = pixels_s[s];
    set.pixel_t[i] = pixels_t[t];
    if (!points_s.empty()) set.point_s[i] = points_s[s];
    if (!points_t.empty()) set.point_t[i] = points_t[t];
    if (!curvatures_s.empty()) set.curvature_s[i] = curvatures_s[s];
    if (!curvatures_t.empty()) set.curvature_t[i] = curvatures_t[t];
  }
  return set;
}

// ---- Angle ----

void AngleFilterOptions::Check() const {
  CheckLimits(*this);
  Require(threshold_deg < 180, "threshold_deg", "in (0, 180)", threshold_deg);
}

double MatchLineAngleDeg(const Eigen::Vector2f& ps, const Eigen::Vector2f& pt, int image_width_px) {
  const double dx = double(pt.x()) + image_width_px - double(ps.x());
  const double dy = double(pt.y()) - double(ps.y());
  return std::atan2(dy, dx) * (180.0 / M_PI);
}

FilterStats AngleFilter(const AngleFilterOptions& opts, int image_width_px, CorrespondenceSet* set) {
  CheckSetSizes(*set);
  if (image_width_px <= 0)
    throw InputError("correspondences", "angle filter needs the image width, got " + std::to_string(image_width_px));
  std::vector<double> angle(set->size());
  for (size_t i = 0; i < set->size(); ++i)
    angle[i] = MatchLineAngleDeg(set->pixel_s[i], set->pixel_t[i], image_width_px);
  return CentreSpreadFilter(angle, opts.threshold_deg, opts.std_factor, opts.centre, opts.max_iterations,
                            opts.min_pairs, RejectReason::kAngle, set);
}

// ---- Lift ----

void LiftOptions::Check() const {
  CheckLimits(*this);
  Require(max_depth_m == 0 || max_depth_m > min_depth_m, "max_depth_m",
          fmt::format("0 (no limit) or above min_depth_m ({})", min_depth_m), max_depth_m);
}

FilterStats LiftFilter(const LiftOptions& opts, CorrespondenceSet* set) {
  CheckSetSizes(*set);
  FilterStats st;
  st.iterations = 1;
  auto valid = [&](const Eigen::Vector3d& p) {
    return Finite(p) && p.z() > opts.min_depth_m && (opts.max_depth_m <= 0 || p.z() <= opts.max_depth_m);
  };
  for (size_t i = 0; i < set->size(); ++i) {
    if (set->reason[i] != RejectReason::kKept) continue;
    ++st.input;
    if (!valid(set->point_s[i]) || !valid(set->point_t[i])) {
      set->reason[i] = RejectReason::kNoDepth;
      ++st.rejected;
    }
  }
  return st;
}

std::vector<Eigen::Vector3d> LiftKeypoints(const cv::Mat& depth_m, const Intrinsics& intr,
                                           const std::vector<Eigen::Vector2f>& pixels) {
  if (depth_m.type() != CV_32FC1) throw InputError("depth", "depth image must be CV_32FC1 metres");
  std::vector<Eigen::Vector3d> out(pixels.size(), Eigen::Vector3d::Constant(kNaN));
  for (size_t i = 0; i < pixels.size(); ++i) {
    const int u = static_cast<int>(std::lround(pixels[i].x())), v = static_cast<int>(std::lround(pixels[i].y()));
    if (u < 0 || v < 0 || u >= depth_m.cols || v >= depth_m.rows) continue;
    const float z = depth_m.at<float>(v, u);
    if (!(z > 0.f) || !std::isfinite(z)) continue;
    out[i] = intr.Backproject(pixels[i].x(), pixels[i].y(), z);
  }
  return out;
}

// ---- Distance ----

void DistanceFilterOptions::Check() const { CheckLimits(*this); }

FilterStats DistanceFilter(const DistanceFilterOptions& opts, CorrespondenceSet* set) {
  CheckSetSizes(*set);
  std::vector<double> d(set->size());
  for (size_t i = 0; i < set->size(); ++i) d[i] = (set->point_t[i] - set->point_s[i]).norm();
  return CentreSpreadFilter(d, opts.threshold_m, opts.std_factor, opts.centre, opts.max_iterations, opts.min_pairs,
                            RejectReason::kDistance, set);
}

// ---- Rigid distance ----

void RigidDistanceFilterOptions::Check() const {
  CheckLimits(*this);
  Require(tolerance_m > 0 || relative_tolerance > 0, "tolerance_m", "> 0 when relative_tolerance is 0", tolerance_m);
}

FilterStats RigidDistanceFilter(const RigidDistanceFilterOptions& opts, uint64_t seed, CorrespondenceSet* set) {
  CheckSetSizes(*set);
  FilterStats st;
  const std::vector<int> kept = set->KeptIndices();
  const int n = static_cast<int>(kept.size());
  st.input = n;
  if (n < opts.min_pairs) return st;
  // Edges are drawn and tested once; later passes only drop the edges to rejected partners.
  std::mt19937_64 rng(seed);
  const bool all = n - 1 <= opts.partners;
  const int per = all ? n - 1 : opts.partners;
  std::vector<int> partner(size_t(n) * per);
  std::vector<char> agree(size_t(n) * per);
  for (int a = 0; a < n; ++a) {
    const Eigen::Vector3d& ps = set->point_s[kept[a]];
    const Eigen::Vector3d& pt = set->point_t[kept[a]];
    for (int k = 0; k < per; ++k) {
      int b;
      if (all) {
        b = k < a ? k : k + 1;
      } else {
        b = UniformIndex(rng, n - 1);
        if (b >= a) ++b;  // uniform over the others
      }
      const double ls = (set->point_s[kept[b]] - ps).norm(), lt = (set->point_t[kept[b]] - pt).norm();
      partner[size_t(a) * per + k] = b;
      agree[size_t(a) * per + k] = std::abs(ls - lt) <= opts.tolerance_m + opts.relative_tolerance * std::max(ls, lt);
    }
  }
  std::vector<char> alive(n, 1);
  int alive_count = n;
  while (st.iterations < opts.max_iterations && alive_count >= opts.min_pairs) {
    ++st.iterations;
    std::vector<int> drop;
    for (int a = 0; a < n; ++a) {
      if (!alive[a]) continue;
      int ok = 0, total = 0;
      for (int k = 0; k < per; ++k) {
        if (!alive[partner[size_t(a) * per + k]]) continue;
        ok += agree[size_t(a) * per + k];
        ++total;
      }
      if (total > 0 && ok < opts.min_agree_fraction * total) drop.push_back(a);
    }
    if (drop.empty()) break;
    Drop(drop, kept, RejectReason::kRigidDistance, &alive, &alive_count, &st, set);
  }
  return st;
}

// ---- Area ----

void AreaFilterOptions::Check() const {
  CheckLimits(*this);
  Require(threshold_m2 > 0 || relative_tolerance > 0, "threshold_m2", "> 0 when relative_tolerance is 0", threshold_m2);
}

namespace {

// The triangles of the area test, vertices as indices into kept, and whether each one's source
// and target areas disagree.
struct AreaTriangles {
  std::vector<std::array<int, 3>> tri;
  std::vector<char> bad;
};

// Draws per_point triangles at every kept entry (random partners or its nearest neighbours)
// and tests each once.
AreaTriangles TestTriangles(const AreaFilterOptions& opts, uint64_t seed, const std::vector<int>& kept, int per_point,
                            const CorrespondenceSet& set) {
  const int n = static_cast<int>(kept.size());
  std::mt19937_64 rng(seed);
  const size_t nt = size_t(n) * per_point;
  AreaTriangles out;
  out.tri.resize(nt);
  out.bad.resize(nt);
  // Compact float copies of the kept points (cache friendly; float is ample for areas of m^2 scale
  // against a 2.5e-5 m^2 tolerance).
  std::vector<Eigen::Vector3f> ps(n), pt(n);
  for (int a = 0; a < n; ++a) {
    ps[a] = set.point_s[kept[a]].cast<float>();
    pt[a] = set.point_t[kept[a]].cast<float>();
  }
  const float thr = static_cast<float>(opts.threshold_m2), rel = static_cast<float>(opts.relative_tolerance);
  // kNearest: the per_point + 1 nearest kept neighbours of each entry in the source frame, by
  // (distance, index) as a brute-force scan would give them (k-d tree, knn.h).
  std::vector<int> nn;
  const int k_nn = per_point + 1;
  if (opts.selection == TriangleSelection::kNearest) {
    std::vector<Eigen::Vector3d> src(n);
    for (int a = 0; a < n; ++a) src[a] = set.point_s[kept[a]];
    NearestNeighbours(src, k_nn, &nn);
  }
  for (int a = 0; a < n; ++a) {
    const Eigen::Vector3f s0 = ps[a], t0 = pt[a];
    for (int m = 0; m < per_point; ++m) {
      int b, c;
      if (opts.selection == TriangleSelection::kRandom) {
        // Two distinct partners != a, uniform; both indices from one 64-bit draw.
        const uint64_t r = rng();
        b = static_cast<int>(((r >> 32) * static_cast<uint64_t>(n - 1)) >> 32);
        if (b >= a) ++b;
        c = static_cast<int>(((r & 0xffffffffull) * static_cast<uint64_t>(n - 2)) >> 32);
        const int lo = std::min(a, b), hi = std::max(a, b);
        if (c >= lo) ++c;
        if (c >= hi) ++c;
      } else {
        b = nn[size_t(a) * k_nn + m];
        c = nn[size_t(a) * k_nn + m + 1];
      }
      const float as = 0.5f * (ps[b] - s0).cross(ps[c] - s0).norm();
      const float at = 0.5f * (pt[b] - t0).cross(pt[c] - t0).norm();
      const size_t e = size_t(a) * per_point + m;
      out.tri[e] = {a, b, c};
      out.bad[e] = std::abs(as - at) > thr + rel * std::max(as, at);
    }
  }
  return out;
}

// The bad-vote fraction above which an entry is dropped in this pass: max_bad_fraction, or with
// `adaptive` midway between the typical (true) entry's bad fraction and 1 if that is lower (header).
double BadFractionLimit(const AreaFilterOptions& opts, const std::vector<char>& alive, const std::vector<int>& nbad,
                        const std::vector<int>& total, int alive_count) {
  double limit = opts.max_bad_fraction;
  if (opts.adaptive) {
    const int n = static_cast<int>(alive.size());
    std::vector<double> f;
    f.reserve(alive_count);
    for (int a = 0; a < n; ++a)
      if (alive[a] && total[a] > 0) f.push_back(double(nbad[a]) / total[a]);
    if (!f.empty()) limit = std::min(limit, 0.5 * (1.0 + Median(f)));
  }
  return limit;
}

}  // namespace

FilterStats AreaFilter(const AreaFilterOptions& opts, uint64_t seed, CorrespondenceSet* set) {
  CheckSetSizes(*set);
  FilterStats st;
  const std::vector<int> kept = set->KeptIndices();
  const int n = static_cast<int>(kept.size());
  st.input = n;
  if (n < opts.min_pairs) return st;
  // Each triangle votes for its three vertices, so a point takes part in triangles_per_point
  // triangles on average while only a third of them is drawn per point. Triangles are drawn and
  // tested once; later passes drop the triangles with a rejected vertex and re-vote.
  const int per = std::max(1, (opts.triangles_per_point + 2) / 3);
  const int per_point = opts.selection == TriangleSelection::kRandom ? per : std::min(per, n - 2);
  const AreaTriangles tested = TestTriangles(opts, seed, kept, per_point, *set);
  const size_t nt = tested.tri.size();
  std::vector<char> alive(n, 1);
  std::vector<int> nbad(n), total(n);
  int alive_count = n;
  while (st.iterations < opts.max_iterations && alive_count >= opts.min_pairs) {
    ++st.iterations;
    std::fill(nbad.begin(), nbad.end(), 0);
    std::fill(total.begin(), total.end(), 0);
    for (size_t e = 0; e < nt; ++e) {
      const auto& t = tested.tri[e];
      if (!alive[t[0]] || !alive[t[1]] || !alive[t[2]]) continue;
      for (int v : t) {
        nbad[v] += tested.bad[e];
        ++total[v];
      }
    }
    const double limit = BadFractionLimit(opts, alive, nbad, total, alive_count);
    std::vector<int> drop;
    for (int a = 0; a < n; ++a)
      if (alive[a] && total[a] > 0 && nbad[a] > limit * total[a]) drop.push_back(a);
    if (drop.empty()) break;
    Drop(drop, kept, RejectReason::kArea, &alive, &alive_count, &st, set);
  }
  return st;
}

// ---- Curvature ----

void CurvatureFilterOptions::Check() const { CheckLimits(*this); }

FilterStats CurvatureFilter(const CurvatureFilterOptions& opts, CorrespondenceSet* set) {
  CheckSetSizes(*set);
  FilterStats st;
  st.iterations = 1;
  for (size_t i = 0; i < set->size(); ++i) {
    if (set->reason[i] != RejectReason::kKept) continue;
    ++st.input;
    const float cs = set->curvature_s[i], ct = set->curvature_t[i];
    const bool defined = std::isfinite(cs) && std::isfinite(ct);
    if (defined ? std::abs(double(cs) - double(ct)) > opts.max_difference : opts.reject_undefined) {
      set->reason[i] = RejectReason::kCurvature;
      ++st.rejected;
    }
  }
  return st;
}

}  // namespace recon
