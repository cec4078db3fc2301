// The ordered filter chain: option checks, failure statuses, bookkeeping, determinism across
// thread counts, precision / recall on a synthetic pair with 30% wrong matches, and on a real
// TUM fr1/desk pair with ground-truth correspondences.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/curvature.h"
#include "pipeline/correspondence/filter_chain.h"
#include "pipeline/correspondence/seeding.h"
#include "tests/support/synthetic_pair.h"

namespace recon {
namespace {

struct PairInput {
  std::vector<Match> matches;
  FrameKeypoints source, target;
  std::vector<bool> inlier;
  Rigid3d truth;
};

PairInput FromSynthetic(const SyntheticPair& p, const CurvatureFilterOptions& c) {
  PairInput in;
  in.matches = p.matches;
  in.inlier = p.inlier;
  in.truth = p.target_from_source;
  in.source.pixels = p.pixels_s;
  in.target.pixels = p.pixels_t;
  in.source.image_width = in.target.image_width = p.intrinsics.width;
  in.source.points = LiftKeypoints(p.depth_s, p.intrinsics, in.source.pixels);
  in.target.points = LiftKeypoints(p.depth_t, p.intrinsics, in.target.pixels);
  in.source.curvatures = ComputeKeypointCurvatures(p.depth_s, p.intrinsics, in.source.pixels, c);
  in.target.curvatures = ComputeKeypointCurvatures(p.depth_t, p.intrinsics, in.target.pixels, c);
  return in;
}

const SyntheticPair& Pair(uint64_t seed) {
  static std::map<uint64_t, SyntheticPair> cache;
  auto it = cache.find(seed);
  if (it == cache.end()) it = cache.emplace(seed, MakeSyntheticPair(SyntheticPairOptions{}, seed)).first;
  return it->second;
}

struct Quality {
  double precision = 0, recall = 0;
  int kept = 0;
};

Quality Score(const FilterChainResult& r, const std::vector<bool>& inlier) {
  Quality q;
  int tp = 0, n_in = 0;
  for (bool b : inlier) n_in += b;
  for (int i : r.kept) tp += inlier[i];
  q.kept = static_cast<int>(r.kept.size());
  q.precision = q.kept ? double(tp) / q.kept : 0.0;
  q.recall = n_in ? double(tp) / n_in : 0.0;
  return q;
}

double RotErrDeg(const Rigid3d& a, const Rigid3d& b) { return (a * b.Inverse()).AngleRad() * 180.0 / M_PI; }

std::string KeyOf(const FilterChainOptions& o) {
  try {
    o.Check();
  } catch (const ConfigError& e) {
    return e.key().empty() ? "?" : e.key();
  }
  return "";
}

TEST(CorrespondenceChain, CheckRejectsUnknownRepeatedAndMisorderedSteps) {
  FilterChainOptions o;
  EXPECT_EQ(KeyOf(o), "");
  EXPECT_EQ(KeyOf(FilterChainOptions::Paper()), "");
  o.steps = {"angle", "lift", "icp"};
  EXPECT_EQ(KeyOf(o), "steps");
  o.steps = {"angle", "distance", "lift"};  // 3-D before lift
  EXPECT_EQ(KeyOf(o), "steps");
  o.steps = {"ransac"};  // 3-D without lift
  EXPECT_EQ(KeyOf(o), "steps");
  o.steps = {"lift", "area", "area"};
  EXPECT_EQ(KeyOf(o), "steps");
  o.steps = {"lift", "rigid_distance", "angle", "ransac"};  // angle may come anywhere
  EXPECT_EQ(KeyOf(o), "");
  o.steps = {};
  EXPECT_EQ(KeyOf(o), "");
  o = FilterChainOptions{};
  o.area.triangles_per_point = 0;  // sub-options are checked too
  EXPECT_EQ(KeyOf(o), "area.triangles_per_point");
  o = FilterChainOptions{};
  o.min_inliers = -1;
  EXPECT_EQ(KeyOf(o), "min_inliers");
}

TEST(CorrespondenceChain, DefaultChainOnSyntheticPairMeetsPrecisionAndRecall) {
  // ~1000 matches at 0.5-3 m, Kinect depth noise, 0.3 px keypoint noise, 30% wrong matches.
  const FilterChainOptions o;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const PairInput in = FromSynthetic(Pair(seed), o.curvature);
    ASSERT_GE(in.matches.size(), 990u);
    const FilterChainResult r = ApplyFilterChain(o, in.matches, in.source, in.target, PairSeed(42, 0, seed));
    ASSERT_EQ(r.status, PairStatus::kOk) << "seed " << seed;
    const Quality q = Score(r, in.inlier);
    EXPECT_GE(q.precision, 0.99) << "seed " << seed;
    EXPECT_GE(q.recall, 0.80) << "seed " << seed;
    ASSERT_TRUE(r.has_transform);
    EXPECT_LT(RotErrDeg(r.target_from_source, in.truth), 0.05) << "seed " << seed;
    EXPECT_LT((r.target_from_source.translation - in.truth.translation).norm(), 0.002) << "seed " << seed;
    // The angle filter alone removes most wrong matches and no true one here.
    int angle_true = 0;
    for (size_t i = 0; i < r.reasons.size(); ++i) angle_true += r.reasons[i] == RejectReason::kAngle && in.inlier[i];
    EXPECT_GE(r.Count(RejectReason::kAngle), 200);
    EXPECT_LE(angle_true, 3);
  }
}

TEST(CorrespondenceChain, StepReportsAddUp) {
  const FilterChainOptions o;
  const PairInput in = FromSynthetic(Pair(1), o.curvature);
  const FilterChainResult r = ApplyFilterChain(o, in.matches, in.source, in.target, 7);
  ASSERT_EQ(r.steps.size(), o.steps.size());
  int input = static_cast<int>(in.matches.size()), rejected = 0;
  for (size_t k = 0; k < r.steps.size(); ++k) {
    const StepReport& s = r.steps[k];
    EXPECT_EQ(s.name, o.steps[k]);
    EXPECT_TRUE(s.ran);
    EXPECT_EQ(s.input, input) << s.name;
    EXPECT_GE(s.time_us, 0.0);
    EXPECT_GE(s.iterations, 1);
    input -= s.rejected;
    rejected += s.rejected;
  }
  EXPECT_EQ(static_cast<int>(r.kept.size()), input);
  EXPECT_EQ(static_cast<int>(r.reasons.size()) - rejected, input);
  EXPECT_EQ(r.steps.back().iterations, 18);  // paper RANSAC: L = 18
  // Each step's reason code.
  const std::map<std::string, RejectReason> code = {
      {"angle", RejectReason::kAngle}, {"lift", RejectReason::kNoDepth},        {"distance", RejectReason::kDistance},
      {"area", RejectReason::kArea},   {"curvature", RejectReason::kCurvature}, {"ransac", RejectReason::kRansac}};
  for (const StepReport& s : r.steps) EXPECT_EQ(r.Count(code.at(s.name)), s.rejected) << s.name;
  // The RANSAC inliers are the kept matches.
  EXPECT_EQ(r.ransac.inliers, r.kept);
}

TEST(CorrespondenceChain, OrderAndSelectionOfStepsAreHonoured) {
  FilterChainOptions o;
  const PairInput in = FromSynthetic(Pair(2), o.curvature);
  o.steps = {"lift", "rigid_distance", "ransac"};
  o.ransac.method = RansacMethod::kAdaptive;
  const FilterChainResult r = ApplyFilterChain(o, in.matches, in.source, in.target, 3);
  EXPECT_EQ(r.status, PairStatus::kOk);
  EXPECT_EQ(r.Count(RejectReason::kAngle), 0);
  EXPECT_GT(r.Count(RejectReason::kRigidDistance), 150);
  const Quality q = Score(r, in.inlier);
  EXPECT_GE(q.precision, 0.99);
  EXPECT_GE(q.recall, 0.80);
  // 2-D only: no transform, status from the match count.
  o.steps = {"angle"};
  const FilterChainResult a = ApplyFilterChain(o, in.matches, in.source, in.target, 3);
  EXPECT_EQ(a.status, PairStatus::kOk);
  EXPECT_FALSE(a.has_transform);
  EXPECT_EQ(a.Count(RejectReason::kKept), static_cast<int>(a.kept.size()));
  // Paper chain (seed 000 thresholds, no RANSAC) runs and reports; its absolute area rule is strict.
  const FilterChainOptions paper = FilterChainOptions::Paper();
  const FilterChainResult p = ApplyFilterChain(paper, in.matches, in.source, in.target, 3);
  EXPECT_FALSE(p.has_transform);
  EXPECT_EQ(p.steps.size(), 5u);
  EXPECT_GT(p.Count(RejectReason::kArea), 0);
}

TEST(CorrespondenceChain, DeterministicAndIndependentOfThreadCount) {
  const FilterChainOptions o;
  std::vector<PairInput> inputs;
  for (uint64_t s = 1; s <= 3; ++s) inputs.push_back(FromSynthetic(Pair(s), o.curvature));
  const int n = 12;
  std::vector<FilterChainResult> serial(n), parallel(n);
  for (int k = 0; k < n; ++k)
    serial[k] =
        ApplyFilterChain(o, inputs[k % 3].matches, inputs[k % 3].source, inputs[k % 3].target, PairSeed(9, k, k + 1));
#pragma omp parallel for num_threads(4) schedule(dynamic)
  for (int k = 0; k < n; ++k)
    parallel[k] =
        ApplyFilterChain(o, inputs[k % 3].matches, inputs[k % 3].source, inputs[k % 3].target, PairSeed(9, k, k + 1));
  for (int k = 0; k < n; ++k) {
    EXPECT_EQ(serial[k].reasons, parallel[k].reasons) << k;
    EXPECT_EQ(serial[k].target_from_source.ToMatrix(), parallel[k].target_from_source.ToMatrix()) << k;
  }
}

TEST(CorrespondenceChain, FailuresGiveAStatusNotACrash) {
  const FilterChainOptions o;
  // Zero matches (and zero keypoints).
  const FilterChainResult z =
      ApplyFilterChain(o, {}, FrameKeypoints{{}, {}, {}, 640}, FrameKeypoints{{}, {}, {}, 640}, 1);
  EXPECT_EQ(z.status, PairStatus::kTooFewMatches);
  EXPECT_TRUE(z.kept.empty());
  EXPECT_FALSE(z.has_transform);
  for (const StepReport& s : z.steps) EXPECT_FALSE(s.ran);
  // All depth invalid.
  PairInput in = FromSynthetic(Pair(1), o.curvature);
  for (auto& p : in.source.points) p = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const FilterChainResult d = ApplyFilterChain(o, in.matches, in.source, in.target, 1);
  EXPECT_EQ(d.status, PairStatus::kTooFewWithDepth);
  EXPECT_TRUE(d.kept.empty());
  EXPECT_EQ(d.Count(RejectReason::kNoDepth) + d.Count(RejectReason::kAngle), static_cast<int>(in.matches.size()));
  EXPECT_FALSE(d.steps[2].ran);  // distance never ran
  // Zero-depth images give the same status through LiftKeypoints.
  const SyntheticPair& sp = Pair(1);
  PairInput zd = FromSynthetic(sp, o.curvature);
  zd.source.points = LiftKeypoints(cv::Mat::zeros(sp.depth_s.size(), CV_32F), sp.intrinsics, zd.source.pixels);
  EXPECT_EQ(ApplyFilterChain(o, zd.matches, zd.source, zd.target, 1).status, PairStatus::kTooFewWithDepth);
  // Only wrong matches: RANSAC finds no consensus worth keeping.
  PairInput junk = FromSynthetic(Pair(1), o.curvature);
  std::mt19937_64 rng(3);
  std::shuffle(junk.target.points.begin(), junk.target.points.end(), rng);
  FilterChainOptions strict = o;
  strict.steps = {"lift", "ransac"};
  strict.min_inliers = 100;
  const FilterChainResult j = ApplyFilterChain(strict, junk.matches, junk.source, junk.target, 1);
  EXPECT_EQ(j.status, PairStatus::kTooFewInliers);
  // Few matches.
  const std::vector<Match> three(in.matches.begin(), in.matches.begin() + 3);
  EXPECT_EQ(ApplyFilterChain(o, three, in.source, in.target, 1).status, PairStatus::kTooFewMatches);
}

TEST(CorrespondenceChain, MissingPerKeypointInputsThrow) {
  const FilterChainOptions o;
  PairInput in = FromSynthetic(Pair(1), o.curvature);
  PairInput no_curv = in;
  no_curv.target.curvatures.clear();
  EXPECT_THROW(ApplyFilterChain(o, in.matches, in.source, no_curv.target, 1), InputError);
  PairInput no_pts = in;
  no_pts.source.points.clear();
  EXPECT_THROW(ApplyFilterChain(o, in.matches, no_pts.source, in.target, 1), InputError);
  PairInput no_w = in;
  no_w.source.image_width = 0;
  EXPECT_THROW(ApplyFilterChain(o, in.matches, no_w.source, in.target, 1), InputError);
  std::vector<Match> bad = in.matches;
  bad[0].t = 100000;
  EXPECT_THROW(ApplyFilterChain(o, bad, in.source, in.target, 1), InputError);
}

// ---- Real data: TUM fr1/desk, two frames 2 apart, correspondences from the ground truth ----

struct TumFrame {
  double t = 0;
  std::string depth_path;
};

Eigen::Vector2d Distort(const Eigen::Vector2d& x, const std::array<double, 5>& d) {
  const double r2 = x.squaredNorm(), k = 1 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
  return {x.x() * k + 2 * d[2] * x.x() * x.y() + d[3] * (r2 + 2 * x.x() * x.x()),
          x.y() * k + d[2] * (r2 + 2 * x.y() * x.y()) + 2 * d[3] * x.x() * x.y()};
}

Eigen::Vector2d Undistort(const Eigen::Vector2d& xd, const std::array<double, 5>& d) {
  Eigen::Vector2d x = xd;
  for (int i = 0; i < 30; ++i) x += xd - Distort(x, d);  // fixed point; converges for TUM fr1
  return x;
}

Rigid3d PoseAt(const std::vector<std::pair<double, Rigid3d>>& gt, double t) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const auto& a, double v) { return a.first < v; });
  RECON_CHECK(it != gt.begin() && it != gt.end());
  const auto& b = *it;
  const auto& a = *(it - 1);
  const double w = (t - a.first) / (b.first - a.first);
  return Rigid3d(a.second.rotation.slerp(w, b.second.rotation),
                 (1 - w) * a.second.translation + w * b.second.translation);
}

TEST(CorrespondenceChain, RealTumPairWithGroundTruthCorrespondences) {
  const std::string dir = std::string(RECON_SHARED_DATA) + "/tum_fr1_desk_9frames";
  if (!std::filesystem::exists(dir + "/associations.txt")) GTEST_SKIP() << "SKIPPED: ../shared/data not found";
  std::vector<TumFrame> frames;
  {
    std::ifstream f(dir + "/associations.txt");
    std::string line;
    while (std::getline(f, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      double trgb, tdepth;
      std::string rgb, depth;
      ss >> trgb >> rgb >> tdepth >> depth;
      frames.push_back({tdepth, dir + "/" + depth});
    }
  }
  std::vector<std::pair<double, Rigid3d>> gt;
  {
    std::ifstream f(dir + "/groundtruth.txt");
    std::string line;
    while (std::getline(f, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      double t, tx, ty, tz, qx, qy, qz, qw;
      ss >> t >> tx >> ty >> tz >> qx >> qy >> qz >> qw;
      gt.push_back({t, Rigid3d(Eigen::Quaterniond(qw, qx, qy, qz), Eigen::Vector3d(tx, ty, tz))});
    }
  }
  ASSERT_GE(frames.size(), 3u);
  Intrinsics K;
  K.fx = 517.3, K.fy = 516.5, K.cx = 318.6, K.cy = 255.3;
  K.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
  auto load = [](const std::string& p) {
    const cv::Mat raw = cv::imread(p, cv::IMREAD_UNCHANGED);
    RECON_CHECK(raw.type() == CV_16UC1);
    cv::Mat m;
    raw.convertTo(m, CV_32F, 1.0 / 5000.0);
    return m;
  };
  const cv::Mat d0 = load(frames[0].depth_path), d1 = load(frames[2].depth_path);
  // target_from_source = cam1_from_world * world_from_cam0.
  const Rigid3d truth = PoseAt(gt, frames[2].t).Inverse() * PoseAt(gt, frames[0].t);
  auto backproject = [&](const cv::Mat& d, const Eigen::Vector2f& px) -> Eigen::Vector3d {
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= d.cols || v >= d.rows || !(d.at<float>(v, u) > 0))
      return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    const Eigen::Vector2d x = Undistort({(px.x() - K.cx) / K.fx, (px.y() - K.cy) / K.fy}, K.distortion);
    return Eigen::Vector3d(x.x(), x.y(), 1.0) * d.at<float>(v, u);
  };

  PairInput in;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> uu(20, 619), uv(20, 459);
  while (in.matches.size() < 800) {
    const Eigen::Vector2f ps(static_cast<float>(uu(rng)), static_cast<float>(uv(rng)));
    const Eigen::Vector3d p = backproject(d0, ps);
    if (!p.allFinite()) continue;
    const Eigen::Vector3d q = truth * p;
    const Eigen::Vector2d xd = Distort({q.x() / q.z(), q.y() / q.z()}, K.distortion);
    const Eigen::Vector2f pt(static_cast<float>(K.fx * xd.x() + K.cx), static_cast<float>(K.fy * xd.y() + K.cy));
    if (!(pt.x() >= 0 && pt.y() >= 0 && pt.x() <= 639 && pt.y() <= 479)) continue;
    const Eigen::Vector3d qo = backproject(d1, pt);
    if (!qo.allFinite() || std::abs(qo.z() - q.z()) > 0.03 + 0.02 * q.z()) continue;  // occluded / no depth
    const int k = static_cast<int>(in.matches.size());
    in.matches.push_back({k, k, 0.f});
    in.source.pixels.push_back(ps);
    in.target.pixels.push_back(pt);
    in.inlier.push_back(true);
  }
  for (size_t k = 0; k < in.matches.size(); k += 10)
    for (int r = 0; r < 3; ++r) {  // 3 of every 10 become wrong matches
      const size_t i = k + r * 3;
      Eigen::Vector2f w;
      do {
        w = Eigen::Vector2f(static_cast<float>(uu(rng)), static_cast<float>(uv(rng)));
      } while ((w - in.target.pixels[i]).norm() < 20);
      in.target.pixels[i] = w;
      in.inlier[i] = false;
    }
  const FilterChainOptions o;
  for (const auto& px : in.source.pixels) in.source.points.push_back(backproject(d0, px));
  for (const auto& px : in.target.pixels) in.target.points.push_back(backproject(d1, px));
  in.source.curvatures = ComputeKeypointCurvatures(d0, K, in.source.pixels, o.curvature);
  in.target.curvatures = ComputeKeypointCurvatures(d1, K, in.target.pixels, o.curvature);
  in.source.image_width = in.target.image_width = 640;

  const FilterChainResult r = ApplyFilterChain(o, in.matches, in.source, in.target, PairSeed(1, 0, 2));
  ASSERT_EQ(r.status, PairStatus::kOk);
  const Quality q = Score(r, in.inlier);
  std::printf("TUM fr1/desk 0->2: kept %d precision %.4f recall %.4f; rot err %.3f deg, trans err %.1f mm\n", q.kept,
              q.precision, q.recall, RotErrDeg(r.target_from_source, truth),
              1000 * (r.target_from_source.translation - truth.translation).norm());
  for (const StepReport& s : r.steps) {
    int wrong = 0;
    for (size_t i = 0; i < r.reasons.size(); ++i)
      wrong += !in.inlier[i] && r.steps[&s - &r.steps[0]].ran && r.reasons[i] != RejectReason::kKept &&
               std::string(ToString(r.reasons[i])) == (s.name == "lift" ? "no_depth" : s.name);
    std::printf("  %-10s in %4d rejected %4d (wrong matches %d)\n", s.name.c_str(), s.input, s.rejected, wrong);
  }
  // Measured: precision 1.0, recall 0.977, 0.155 deg, 4.7 mm (the ground truth itself and the
  // colour/depth time offset limit the pose agreement).
  EXPECT_GE(q.precision, 0.98);
  EXPECT_GE(q.recall, 0.85);
  EXPECT_LT(RotErrDeg(r.target_from_source, truth), 0.5);
  EXPECT_LT((r.target_from_source.translation - truth.translation).norm(), 0.015);
}

}  // namespace
}  // namespace recon
