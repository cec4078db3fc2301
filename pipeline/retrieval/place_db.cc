#include "pipeline/retrieval/place_db.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <mutex>
#include <numeric>

#include "pipeline/core/error.h"
#include "pipeline/core/seed.h"
#include "pipeline/features/feature_set.h"
#include "pipeline/io/file_util.h"

namespace recon {

const char* ToString(PlaceRanking r) { return r == PlaceRanking::kArea ? "area" : "scan_context"; }

PlaceRanking PlaceRankingFromString(const std::string& s, const std::string& key) {
  if (s == "area") return PlaceRanking::kArea;
  if (s == "scan_context") return PlaceRanking::kScanContext;
  throw ConfigError("unknown ranking '" + s + "' (area | scan_context)", key);
}

RansacOptions PlaceDbOptions::PaperRansac() {
  RansacOptions r;
  r.method = RansacMethod::kPaperGoodsac;
  r.refine = false;
  r.residual_scale = ResidualScale::kNone;
  r.kept_sigma_factor = 0.0;
  return r;
}

MatchOptions PlaceDbOptions::PlaceMatch() {
  MatchOptions m;
  m.ratio = 0.9f;
  return m;
}

void PlaceDbOptions::Check() const {
  PlaceRankingFromString(ranking, "places.ranking");
  if (max_candidates < 1) throw ConfigError("must be >= 1", "places.max_candidates");
  if (max_keypoints < 4) throw ConfigError("must be >= 4", "places.max_keypoints");
  if (point_window_px < 0) throw ConfigError("must be >= 0", "places.point_window_px");
  if (!(up.norm() > 0.5)) throw ConfigError("up axis must be a non-zero vector", "places.up");
  if (context_rings < 1) throw ConfigError("must be >= 1", "places.context_rings");
  if (context_sectors < 4) throw ConfigError("must be >= 4", "places.context_sectors");
  if (!(context_max_radius_m > 0)) throw ConfigError("must be > 0", "places.context_max_radius_m");
  if (context_preselect < 1) throw ConfigError("must be >= 1", "places.context_preselect");
  if (!(context_augment_step_m >= 0)) throw ConfigError("must be >= 0", "places.context_augment_step_m");
  if (context_augment_steps < 1) throw ConfigError("must be >= 1", "places.context_augment_steps");
  if (!(stop_quantile >= 0 && stop_quantile < 1)) throw ConfigError("must be in [0, 1)", "places.stop_quantile");
  match.Check();
  ransac.Check();
  score.Check();
}

namespace {

bool Valid(const cv::Mat& valid, int r, int c) { return valid.at<uint8_t>(r, c) != 0; }
Eigen::Vector3d At(const cv::Mat& points, int r, int c) {
  const cv::Vec3f& p = points.at<cv::Vec3f>(r, c);
  return Eigen::Vector3d(p[0], p[1], p[2]);
}

void CheckImages(const cv::Mat& points, const cv::Mat& valid) {
  if (points.type() != CV_32FC3 || valid.type() != CV_8UC1 || points.size() != valid.size())
    throw InputError("laser frame", "expected CV_32FC3 points and a CV_8UC1 mask of the same size");
}

}  // namespace

double ScanAngularResolution(const cv::Mat& points, const cv::Mat& valid) {
  CheckImages(points, valid);
  std::vector<double> angles;
  for (int r = 0; r < points.rows; ++r)
    for (int c = 0; c + 1 < points.cols; ++c) {
      if (!Valid(valid, r, c) || !Valid(valid, r, c + 1)) continue;
      const Eigen::Vector3d a = At(points, r, c), b = At(points, r, c + 1);
      if (a.norm() <= 0 || b.norm() <= 0) continue;
      angles.push_back(std::atan2(a.cross(b).norm(), a.dot(b)));
    }
  if (angles.empty()) return 0.0;
  const size_t mid = angles.size() / 2;
  std::nth_element(angles.begin(), angles.begin() + long(mid), angles.end());
  return angles[mid];
}

double ScanLineArea(const cv::Mat& points, const cv::Mat& valid, double alpha_rad) {
  CheckImages(points, valid);
  double best = 0.0;
  for (int r = 0; r < points.rows; ++r) {
    double sum = 0.0;
    for (int c = 0; c + 1 < points.cols; ++c)
      if (Valid(valid, r, c) && Valid(valid, r, c + 1)) sum += At(points, r, c).norm() * At(points, r, c + 1).norm();
    best = std::max(best, 0.5 * std::sin(alpha_rad) * sum);
  }
  return best;
}

namespace {

// The returns in the context's horizontal basis (x along the projected forward axis, y = up x x)
// and their heights above the scan's lowest return (z), m.
using HorizontalReturns = std::vector<Eigen::Vector3f>;

HorizontalReturns ReturnsOf(const cv::Mat& points, const cv::Mat& valid, const PlaceDbOptions& o) {
  CheckImages(points, valid);
  const Eigen::Vector3d up = o.up.normalized();
  // Horizontal basis: the sensor's forward axis (z, or x when z is nearly vertical) projected.
  Eigen::Vector3d f = std::abs(up.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d e1 = (f - f.dot(up) * up).normalized(), e2 = up.cross(e1);
  double low = std::numeric_limits<double>::infinity();
  for (int r = 0; r < points.rows; ++r)
    for (int c = 0; c < points.cols; ++c)
      if (Valid(valid, r, c)) low = std::min(low, At(points, r, c).dot(up));
  HorizontalReturns h;
  for (int r = 0; r < points.rows; ++r)
    for (int c = 0; c < points.cols; ++c) {
      if (!Valid(valid, r, c)) continue;
      const Eigen::Vector3d p = At(points, r, c);
      // + 1 mm: a return at the lowest height is not an empty cell.
      h.emplace_back(float(p.dot(e1)), float(p.dot(e2)), float(p.dot(up) - low + 1e-3));
    }
  return h;
}

void ContextOf(const HorizontalReturns& h, const Eigen::Vector2d& offset, const PlaceDbOptions& o,
               Eigen::MatrixXf* context, Eigen::VectorXf* ring_key) {
  context->setZero(o.context_rings, o.context_sectors);
  for (const Eigen::Vector3f& p : h) {
    const double x = p.x() - offset.x(), y = p.y() - offset.y(), rho = std::hypot(x, y);
    if (rho >= o.context_max_radius_m) continue;
    const int ring = std::min(o.context_rings - 1, int(rho / o.context_max_radius_m * o.context_rings));
    const double az = std::atan2(y, x) + M_PI;  // [0, 2 pi]
    const int sector = std::min(o.context_sectors - 1, int(az / (2 * M_PI) * o.context_sectors));
    float& cell = (*context)(ring, sector);
    cell = std::max(cell, p.z());
  }
  ring_key->setZero(o.context_rings);
  for (int i = 0; i < o.context_rings; ++i)
    (*ring_key)[i] = float((context->row(i).array() > 0).count()) / float(o.context_sectors);
}

}  // namespace

void ScanContext(const cv::Mat& points, const cv::Mat& valid, const PlaceDbOptions& o, Eigen::MatrixXf* context,
                 Eigen::VectorXf* ring_key, const Eigen::Vector2d& offset) {
  ContextOf(ReturnsOf(points, valid, o), offset, o, context, ring_key);
}

std::vector<Eigen::Vector2d> ContextAugmentOffsets(const PlaceDbOptions& o) {
  std::vector<Eigen::Vector2d> out;
  if (!(o.context_augment_step_m > 0)) return out;
  const int k = o.context_augment_steps;
  for (int a = -k; a <= k; ++a)
    for (int b = -k; b <= k; ++b)
      if (a != 0 || b != 0) out.push_back(o.context_augment_step_m * Eigen::Vector2d(a, b));
  return out;
}

double ScanContextDistance(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b) {
  RECON_CHECK(a.rows() == b.rows() && a.cols() == b.cols());
  const int n = int(a.cols());
  // Column cosines of every column pair at once (one small matrix product), then each shift sums
  // its diagonal over the columns occupied in both.
  Eigen::MatrixXf an = a, bn = b;
  std::vector<uint8_t> occ_a(static_cast<size_t>(n)), occ_b(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) {
    const float x = a.col(j).norm(), y = b.col(j).norm();
    occ_a[size_t(j)] = x > 0;
    occ_b[size_t(j)] = y > 0;
    if (x > 0) an.col(j) /= x;
    if (y > 0) bn.col(j) /= y;
  }
  const Eigen::MatrixXf cosines = an.transpose() * bn;
  double best = 2.0;
  for (int shift = 0; shift < n; ++shift) {
    double sum = 0.0;
    int used = 0;
    for (int j = 0; j < n; ++j) {
      const int k = (j + shift) % n;
      if (!occ_a[size_t(j)] || !occ_b[size_t(k)]) continue;
      sum += 1.0 - double(cosines(j, k));
      ++used;
    }
    // Few overlapping columns are no evidence: need at least a sixth of the sectors.
    if (used * 6 >= n) best = std::min(best, sum / used);
  }
  return best;
}

PlaceScene MakePlaceScene(const cv::Mat& points, const cv::Mat& valid, const cv::Mat& ba_u8, const PlaceDbOptions& o,
                          const std::string& session, int frame) {
  CheckImages(points, valid);
  if (ba_u8.type() != CV_8UC1 || ba_u8.size() != points.size())
    throw InputError("laser frame", "expected a CV_8UC1 bearing-angle image of the points' size");
  PlaceScene s;
  s.session = session;
  s.frame = frame;
  cv::Mat range(points.size(), CV_32FC1, cv::Scalar(0));
  for (int r = 0; r < points.rows; ++r)
    for (int c = 0; c < points.cols; ++c)
      if (Valid(valid, r, c)) {
        range.at<float>(r, c) = float(At(points, r, c).norm());
        s.max_range_m = std::max(s.max_range_m, double(range.at<float>(r, c)));
      }
  DetectorOptions det;
  det.max_keypoints = o.max_keypoints;
  FeatureSet fs = DetectFeatures(ba_u8, det);
  AttachLaserPoints(range, points, o.point_window_px, &fs);
  std::vector<int> keep;
  for (size_t i = 0; i < fs.size(); ++i)
    if (fs.HasDepth(i)) keep.push_back(int(i));
  s.descriptors.create(int(keep.size()), fs.descriptors.cols, CV_32F);
  for (size_t k = 0; k < keep.size(); ++k) {
    const int i = keep[k];
    fs.descriptors.row(i).copyTo(s.descriptors.row(int(k)));
    s.pixels.emplace_back(fs.keypoints[size_t(i)].x, fs.keypoints[size_t(i)].y);
    s.laplacian.push_back(fs.keypoints[size_t(i)].laplacian_sign);
    s.points.push_back(fs.points_cam[size_t(i)].cast<double>());
  }
  s.alpha_rad = ScanAngularResolution(points, valid);
  s.area_m2 = ScanLineArea(points, valid, s.alpha_rad);
  const HorizontalReturns h = ReturnsOf(points, valid, o);
  ContextOf(h, Eigen::Vector2d::Zero(), o, &s.context, &s.ring_key);
  for (const Eigen::Vector2d& offset : ContextAugmentOffsets(o)) {
    s.augmented_contexts.emplace_back();
    s.augmented_ring_keys.emplace_back();
    ContextOf(h, offset, o, &s.augmented_contexts.back(), &s.augmented_ring_keys.back());
  }
  return s;
}

PlaceVerification VerifyPlace(const PlaceScene& query, const PlaceScene& candidate, const PlaceDbOptions& o,
                              uint64_t seed) {
  PlaceVerification v;
  v.match_list =
      MatchDescriptors(query.descriptors, candidate.descriptors, query.laplacian, candidate.laplacian, o.match);
  v.matches = int(v.match_list.size());
  if (v.matches < 4) {
    v.reason = "too_few_matches";
    return v;
  }
  std::vector<Eigen::Vector3d> p, pc;
  for (const Match& m : v.match_list) {
    p.push_back(query.points[size_t(m.s)]);
    pc.push_back(candidate.points[size_t(m.t)]);
  }
  const RansacResult rr = EstimateRigidRansac(p, pc, o.ransac, seed);
  v.ransac_ok = rr.ok;
  if (!rr.ok) {
    v.reason = "no_ransac_transform";
    return v;
  }
  v.ransac_inliers = int(rr.inliers.size());
  v.inliers = rr.inliers;
  v.candidate_from_query = rr.target_from_source;
  LoopScoreOptions so = o.score;
  so.d_max_m = candidate.max_range_m > 0 ? candidate.max_range_m : o.score.d_max_m;
  v.score = ScoreCandidateTransform(p, pc, v.candidate_from_query, so);
  v.score.s.clear();  // per-pair weights are not kept in query results
  v.accepted = v.score.accepted;
  v.reason = v.accepted ? "accepted" : "score_below_threshold";
  return v;
}

struct PlaceDatabase::StopCache {
  std::once_flag once;
  double distance = std::numeric_limits<double>::infinity();
};

PlaceDatabase::PlaceDatabase(const PlaceDbOptions& o) : options_(o), stop_(std::make_shared<StopCache>()) {
  options_.Check();
}

double PlaceDatabase::StopDistance() const {
  std::call_once(stop_->once, [&] {
    const int n = int(scenes_.size());
    if (options_.stop_quantile <= 0 || n < 2) return;
    constexpr int kMaxScenes = 200;
    std::vector<int> pick;
    for (int k = 0; k < std::min(n, kMaxScenes); ++k) pick.push_back(int(int64_t(k) * n / std::min(n, kMaxScenes)));
    const bool area = PlaceRankingFromString(options_.ranking, "places.ranking") == PlaceRanking::kArea;
    std::vector<double> d;
    for (size_t a = 0; a < pick.size(); ++a)
      for (size_t b = a + 1; b < pick.size(); ++b) {
        const PlaceScene& x = scenes_[size_t(pick[a])];
        const PlaceScene& y = scenes_[size_t(pick[b])];
        d.push_back(area ? std::abs(x.area_m2 - y.area_m2) : ScanContextDistance(x.context, y.context));
      }
    const size_t k = std::min(d.size() - 1, size_t(options_.stop_quantile * double(d.size())));
    std::nth_element(d.begin(), d.begin() + long(k), d.end());
    stop_->distance = d[k];
  });
  return stop_->distance;
}

int PlaceDatabase::Add(PlaceScene scene) {
  stop_ = std::make_shared<StopCache>();
  const int idx = int(scenes_.size());
  const auto pos = std::lower_bound(by_area_.begin(), by_area_.end(), std::make_pair(scene.area_m2, idx));
  by_area_.insert(pos, {scene.area_m2, idx});
  scenes_.push_back(std::move(scene));
  return idx;
}

std::vector<PlaceCandidate> PlaceDatabase::Rank(const PlaceScene& q, PlaceRanking by, int k) const {
  std::vector<PlaceCandidate> out;
  auto self = [&](int i) { return scenes_[size_t(i)].session == q.session && scenes_[size_t(i)].frame == q.frame; };
  if (by == PlaceRanking::kArea) {
    // Walk outwards from the query's Area in the sorted index: the nearer side first.
    long hi = std::lower_bound(by_area_.begin(), by_area_.end(), std::make_pair(q.area_m2, -1)) - by_area_.begin();
    long lo = hi - 1;
    const long n = long(by_area_.size());
    while (int(out.size()) < k && (lo >= 0 || hi < n)) {
      const double dlo = lo >= 0 ? q.area_m2 - by_area_[size_t(lo)].first : 1e300;
      const double dhi = hi < n ? by_area_[size_t(hi)].first - q.area_m2 : 1e300;
      const bool take_lo = dlo < dhi || (dlo == dhi && by_area_[size_t(lo)].second < by_area_[size_t(hi)].second);
      const auto& e = by_area_[size_t(take_lo ? lo-- : hi++)];
      if (!self(e.second)) out.push_back({e.second, std::abs(e.first - q.area_m2)});
    }
    return out;
  }
  // Scan Context: preselect by ring key, order the preselection by the full distance.
  // A scene's distances are the minima over its contexts (the augmented ones included).
  std::vector<PlaceCandidate> pre;
  for (int i = 0; i < int(scenes_.size()); ++i) {
    const PlaceScene& s = scenes_[size_t(i)];
    if (self(i) || s.ring_key.size() != q.ring_key.size()) continue;
    double d = (s.ring_key - q.ring_key).norm();
    for (const Eigen::VectorXf& rk : s.augmented_ring_keys) d = std::min(d, double((rk - q.ring_key).norm()));
    pre.push_back({i, d});
  }
  auto less = [](const PlaceCandidate& a, const PlaceCandidate& b) {
    return a.distance < b.distance || (a.distance == b.distance && a.scene < b.scene);
  };
  const size_t m = std::min(pre.size(), size_t(std::max(k, options_.context_preselect)));
  std::partial_sort(pre.begin(), pre.begin() + long(m), pre.end(), less);
  pre.resize(m);
  for (PlaceCandidate& c : pre) {
    const PlaceScene& s = scenes_[size_t(c.scene)];
    c.distance = ScanContextDistance(q.context, s.context);
    for (const Eigen::MatrixXf& a : s.augmented_contexts)
      c.distance = std::min(c.distance, ScanContextDistance(q.context, a));
  }
  std::sort(pre.begin(), pre.end(), less);
  if (int(pre.size()) > k) pre.resize(size_t(k));
  return pre;
}

namespace {
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}
}  // namespace

PlaceQueryResult PlaceDatabase::Query(const PlaceScene& q, uint64_t seed) const {
  // Once per database, outside the query's time.
  const double stop = options_.stop_quantile > 0 ? StopDistance() : std::numeric_limits<double>::infinity();
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = ThreadCpuSeconds();
  PlaceQueryResult r;
  r.ranked = Rank(q, PlaceRankingFromString(options_.ranking, "places.ranking"), options_.max_candidates);
  for (const PlaceCandidate& c : r.ranked) {
    if (!r.verified.empty() && c.distance > stop) break;
    PlaceVerification v =
        VerifyPlace(q, scenes_[size_t(c.scene)], options_, MixSeed64(seed ^ (uint64_t(uint32_t(c.scene)) << 20)));
    v.scene = c.scene;
    v.distance = c.distance;
    const bool ok = v.accepted;
    r.verified.push_back(std::move(v));
    if (ok) {
      r.best = c.scene;
      break;
    }
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.cpu_seconds = ThreadCpuSeconds() - c0;
  return r;
}

// File layout (little endian): "RPLACEDB" u32 version, u32 scenes; per scene: u32 session length +
// bytes, i32 frame, f64 max_range, alpha, area, i32 rings, sectors, f32 context, f32 ring key,
// (version 2: i32 augmented contexts, each f32 context and f32 ring key), i32 keypoints, i32 descriptor width, per
// keypoint f32 x y, i8 laplacian, f64 point xyz, f32 descriptor.
namespace {
constexpr char kMagic[8] = {'R', 'P', 'L', 'A', 'C', 'E', 'D', 'B'};
constexpr uint32_t kVersion = 2;  // 1 (no augmented contexts) is still read

template <class T> void Put(std::string* b, const T& v) { b->append(reinterpret_cast<const char*>(&v), sizeof(T)); }

struct Reader {
  const std::vector<uint8_t>& bytes;
  const std::string& path;
  size_t pos = 0;
  template <class T> T Get() {
    if (pos + sizeof(T) > bytes.size()) throw InputError(path, "truncated place database");
    T v;
    std::memcpy(&v, bytes.data() + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  int Count(int limit) {
    const int n = Get<int32_t>();
    if (n < 0 || n > limit) throw InputError(path, fmt::format("corrupt place database (count {})", n));
    return n;
  }
};
}  // namespace

void PlaceDatabase::Save(const std::string& path) const {
  std::string b(kMagic, 8);
  Put(&b, kVersion);
  Put(&b, uint32_t(scenes_.size()));
  for (const PlaceScene& s : scenes_) {
    Put(&b, uint32_t(s.session.size()));
    b += s.session;
    Put(&b, int32_t(s.frame));
    Put(&b, s.max_range_m);
    Put(&b, s.alpha_rad);
    Put(&b, s.area_m2);
    Put(&b, int32_t(s.context.rows()));
    Put(&b, int32_t(s.context.cols()));
    for (int i = 0; i < s.context.size(); ++i) Put(&b, s.context.data()[i]);
    for (int i = 0; i < s.ring_key.size(); ++i) Put(&b, s.ring_key[i]);
    Put(&b, int32_t(s.augmented_contexts.size()));
    for (size_t a = 0; a < s.augmented_contexts.size(); ++a) {
      for (int i = 0; i < s.augmented_contexts[a].size(); ++i) Put(&b, s.augmented_contexts[a].data()[i]);
      for (int i = 0; i < s.augmented_ring_keys[a].size(); ++i) Put(&b, s.augmented_ring_keys[a][i]);
    }
    Put(&b, int32_t(s.points.size()));
    Put(&b, int32_t(s.descriptors.cols));
    for (size_t k = 0; k < s.points.size(); ++k) {
      Put(&b, s.pixels[k].x());
      Put(&b, s.pixels[k].y());
      Put(&b, s.laplacian[k]);
      for (int a = 0; a < 3; ++a) Put(&b, s.points[k][a]);
      for (int c = 0; c < s.descriptors.cols; ++c) Put(&b, s.descriptors.at<float>(int(k), c));
    }
  }
  WriteFileAtomic(path, b);
}

PlaceDatabase PlaceDatabase::Load(const std::string& path, const PlaceDbOptions& o) {
  if (!FileExists(path)) throw InputError(path, "no place database (run `recon places build` first)");
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  if (bytes.size() < 16 || std::memcmp(bytes.data(), kMagic, 8) != 0) throw InputError(path, "not a place database");
  Reader rd{bytes, path, 8};
  const uint32_t version = rd.Get<uint32_t>();
  if (version != 1 && version != kVersion) throw InputError(path, "unsupported place database version");
  const uint32_t n = rd.Get<uint32_t>();
  PlaceDatabase db(o);
  for (uint32_t i = 0; i < n; ++i) {
    PlaceScene s;
    const int len = rd.Count(1 << 16);
    if (rd.pos + size_t(len) > bytes.size()) throw InputError(path, "truncated place database");
    s.session.assign(reinterpret_cast<const char*>(bytes.data() + rd.pos), size_t(len));
    rd.pos += size_t(len);
    s.frame = rd.Get<int32_t>();
    s.max_range_m = rd.Get<double>();
    s.alpha_rad = rd.Get<double>();
    s.area_m2 = rd.Get<double>();
    const int rings = rd.Count(1 << 12), sectors = rd.Count(1 << 12);
    s.context.resize(rings, sectors);
    for (int k = 0; k < s.context.size(); ++k) s.context.data()[k] = rd.Get<float>();
    s.ring_key.resize(rings);
    for (int k = 0; k < rings; ++k) s.ring_key[k] = rd.Get<float>();
    const int augmented = version >= 2 ? rd.Count(1 << 12) : 0;
    for (int a = 0; a < augmented; ++a) {
      s.augmented_contexts.emplace_back(rings, sectors);
      for (int k = 0; k < s.augmented_contexts.back().size(); ++k)
        s.augmented_contexts.back().data()[k] = rd.Get<float>();
      s.augmented_ring_keys.emplace_back(rings);
      for (int k = 0; k < rings; ++k) s.augmented_ring_keys.back()[k] = rd.Get<float>();
    }
    const int kp = rd.Count(1 << 20), width = rd.Count(1 << 12);
    s.descriptors.create(kp, width, CV_32F);
    for (int k = 0; k < kp; ++k) {
      const float x = rd.Get<float>(), y = rd.Get<float>();
      s.pixels.emplace_back(x, y);
      s.laplacian.push_back(rd.Get<int8_t>());
      Eigen::Vector3d p;
      for (int a = 0; a < 3; ++a) p[a] = rd.Get<double>();
      s.points.push_back(p);
      for (int c = 0; c < width; ++c) s.descriptors.at<float>(k, c) = rd.Get<float>();
    }
    db.Add(std::move(s));
  }
  return db;
}

std::vector<PlaceLoop> PlaceLoopCandidates(const std::vector<PlaceScene>& scenes, const PlaceDbOptions& o,
                                           int min_separation, uint64_t seed) {
  PlaceDatabase db(o);
  for (const PlaceScene& s : scenes) db.Add(s);
  std::vector<PlaceLoop> out;
  for (int q = 0; q < int(scenes.size()); ++q) {
    // Only earlier frames at least min_separation away: the loop, not the odometry neighbour.
    const std::vector<PlaceCandidate> ranked =
        db.Rank(scenes[size_t(q)], PlaceRankingFromString(o.ranking, "places.ranking"), int(scenes.size()));
    int tried = 0;
    for (const PlaceCandidate& c : ranked) {
      if (q - c.scene < min_separation) continue;
      if (++tried > o.max_candidates) break;
      const PlaceVerification v =
          VerifyPlace(scenes[size_t(q)], scenes[size_t(c.scene)], o, MixSeed64(seed ^ (uint64_t(q) << 32) ^ c.scene));
      if (v.accepted) {
        out.push_back({q, c.scene, v.score.score, v.candidate_from_query});
        break;
      }
    }
  }
  return out;
}

}  // namespace recon
