// Correspondence filters on hand-made configurations: angle (iteration, bounds, std widening),
// lift, distance (mean vs median), rigid-invariant distance, area (random and nearest
// triangles), curvature (values on analytic depth images and the filter rule), option checks.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "pipeline/core/error.h"
#include "pipeline/core/types.h"
#include "pipeline/correspondence/curvature.h"
#include "pipeline/correspondence/filters.h"

namespace recon {
namespace {

constexpr int kWidth = 640;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

CorrespondenceSet EmptySet(size_t n) {
  CorrespondenceSet s;
  s.pixel_s.assign(n, Eigen::Vector2f::Zero());
  s.pixel_t.assign(n, Eigen::Vector2f::Zero());
  s.point_s.assign(n, Eigen::Vector3d::Constant(kNaN));
  s.point_t.assign(n, Eigen::Vector3d::Constant(kNaN));
  s.curvature_s.assign(n, std::numeric_limits<float>::quiet_NaN());
  s.curvature_t.assign(n, std::numeric_limits<float>::quiet_NaN());
  s.reason.assign(n, RejectReason::kKept);
  return s;
}

// Entry i: a match whose side-by-side line has the given angle (source at (100 + 10 i, 200)).
CorrespondenceSet AngleSet(const std::vector<double>& angles_deg) {
  CorrespondenceSet s = EmptySet(angles_deg.size());
  for (size_t i = 0; i < angles_deg.size(); ++i) {
    const float u = 100.f + 10.f * i;
    s.pixel_s[i] = {u, 200.f};
    // Target at the same u: the line spans exactly kWidth horizontally.
    s.pixel_t[i] = {u, static_cast<float>(200.0 + kWidth * std::tan(angles_deg[i] * M_PI / 180.0))};
  }
  return s;
}

// Points in a 2 x 1.5 x 2 m box at 1-3 m depth, and their images under T; outliers get a target
// moved by `outlier_offset_m` in a random direction.
CorrespondenceSet RigidSet(int n, const Rigid3d& T, const std::vector<int>& outliers, double outlier_offset_m,
                           uint64_t seed, double noise_m = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  CorrespondenceSet s = EmptySet(n);
  for (int i = 0; i < n; ++i) {
    s.point_s[i] = Eigen::Vector3d(u(rng), 0.75 * u(rng), 2.0 + u(rng));
    s.point_t[i] = T * s.point_s[i] + noise_m * Eigen::Vector3d(g(rng), g(rng), g(rng));
  }
  for (int i : outliers) {
    const Eigen::Vector3d dir = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    s.point_t[i] += outlier_offset_m * dir;
  }
  return s;
}

Rigid3d SomeMotion(double angle_deg, const Eigen::Vector3d& t) {
  return Rigid3d(
      Eigen::AngleAxisd(angle_deg * M_PI / 180.0, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix(), t);
}

TEST(CorrespondenceFilters, MatchLineAngle) {
  EXPECT_NEAR(MatchLineAngleDeg({100, 200}, {100, 200}, kWidth), 0.0, 1e-12);
  EXPECT_NEAR(MatchLineAngleDeg({100, 200}, {100, 200 + kWidth}, kWidth), 45.0, 1e-9);  // v down: positive
  EXPECT_NEAR(MatchLineAngleDeg({600, 200}, {0, 100}, kWidth), -atan2(100.0, 40.0) * 180 / M_PI, 1e-9);
}

TEST(CorrespondenceFilters, AngleFilterIteratesUntilNothingIsRemoved) {
  // Ten true pairs at 0 deg, a gross outlier at 40 deg and a mild one at 8 deg.
  // Pass 1: mean 4 -> 40 removed, 8 kept (|8 - 4| <= 5). Pass 2: mean 0.73 -> 8 removed. Pass 3: none.
  std::vector<double> a(10, 0.0);
  a.push_back(40.0);
  a.push_back(8.0);
  CorrespondenceSet s = AngleSet(a);
  AngleFilterOptions o;  // paper: 5 deg around the mean
  const FilterStats st = AngleFilter(o, kWidth, &s);
  EXPECT_EQ(st.input, 12);
  EXPECT_EQ(st.rejected, 2);
  EXPECT_EQ(st.iterations, 3);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(s.reason[i], RejectReason::kKept) << i;
  EXPECT_EQ(s.reason[10], RejectReason::kAngle);
  EXPECT_EQ(s.reason[11], RejectReason::kAngle);
}

TEST(CorrespondenceFilters, AngleFilterIterationsAreBounded) {
  std::vector<double> a(10, 0.0);
  a.push_back(40.0);
  a.push_back(8.0);
  CorrespondenceSet s = AngleSet(a);
  AngleFilterOptions o;
  o.max_iterations = 1;
  const FilterStats st = AngleFilter(o, kWidth, &s);
  EXPECT_EQ(st.iterations, 1);
  EXPECT_EQ(st.rejected, 1);
  EXPECT_EQ(s.reason[10], RejectReason::kAngle);
  EXPECT_EQ(s.reason[11], RejectReason::kKept);
}

TEST(CorrespondenceFilters, AngleFilterStdWideningAndMedianCentre) {
  // True angles spread over +-6 deg (a large motion), one outlier at 60 deg.
  std::vector<double> a;
  for (int i = 0; i < 13; ++i) a.push_back(-6.0 + i);
  a.push_back(60.0);
  {
    // Paper rule: the fixed 5 deg band around the mean loses the extreme true pairs.
    CorrespondenceSet s = AngleSet(a);
    AngleFilter(AngleFilterOptions{}, kWidth, &s);
    EXPECT_EQ(s.reason[13], RejectReason::kAngle);
    EXPECT_EQ(s.reason[0], RejectReason::kAngle);
  }
  {
    // max(5, 2.5 sigma): after the outlier is gone sigma = 3.7 deg, the band 9.35 deg keeps them all.
    CorrespondenceSet s = AngleSet(a);
    AngleFilterOptions o;
    o.std_factor = 2.5;
    const FilterStats st = AngleFilter(o, kWidth, &s);
    EXPECT_EQ(st.rejected, 1);
    EXPECT_EQ(s.reason[13], RejectReason::kAngle);
  }
  {
    // Median centre: the first pass is not pulled by the outlier.
    CorrespondenceSet s = AngleSet({0, 0.5, -0.5, 1, -1, 0.2, 4.5, 30, 35, 40});
    AngleFilterOptions o;
    o.centre = CentreEstimate::kMedian;
    AngleFilter(o, kWidth, &s);
    EXPECT_EQ(s.reason[6], RejectReason::kKept);  // 4.5 is within 5 of the median 0.75
    EXPECT_EQ(s.reason[7], RejectReason::kAngle);
  }
}

TEST(CorrespondenceFilters, FiltersNeverTouchRejectedEntries) {
  std::vector<double> a(10, 0.0);
  a.push_back(70.0);
  CorrespondenceSet s = AngleSet(a);
  s.reason[10] = RejectReason::kRatio;  // already rejected: must neither move nor bias the mean
  s.reason[3] = RejectReason::kMutual;
  const FilterStats st = AngleFilter(AngleFilterOptions{}, kWidth, &s);
  EXPECT_EQ(st.input, 9);
  EXPECT_EQ(st.rejected, 0);
  EXPECT_EQ(s.reason[10], RejectReason::kRatio);
  EXPECT_EQ(s.reason[3], RejectReason::kMutual);
  // Same for a 3-D filter.
  CorrespondenceSet r = RigidSet(30, SomeMotion(0.5, {0.03, 0, 0}), {5}, 1.0, 1);
  r.reason[5] = RejectReason::kAngle;
  DistanceFilter(DistanceFilterOptions{}, &r);
  EXPECT_EQ(r.reason[5], RejectReason::kAngle);
  EXPECT_EQ(r.NumKept(), 29);
}

TEST(CorrespondenceFilters, AngleFilterNeedsTheImageWidth) {
  CorrespondenceSet s = AngleSet({0, 0, 0});
  EXPECT_THROW(AngleFilter(AngleFilterOptions{}, 0, &s), InputError);
}

TEST(CorrespondenceFilters, LiftRejectsMissingDepth) {
  CorrespondenceSet s = EmptySet(5);
  for (int i = 0; i < 5; ++i) {
    s.point_s[i] = {0, 0, 1.0 + i};
    s.point_t[i] = {0, 0, 1.0 + i};
  }
  s.point_s[1] = Eigen::Vector3d::Constant(kNaN);
  s.point_t[2].z() = 0.0;
  s.point_t[3].x() = std::numeric_limits<double>::infinity();
  LiftOptions o;
  FilterStats st = LiftFilter(o, &s);
  EXPECT_EQ(st.rejected, 3);
  EXPECT_EQ(s.reason[0], RejectReason::kKept);
  EXPECT_EQ(s.reason[1], RejectReason::kNoDepth);
  EXPECT_EQ(s.reason[2], RejectReason::kNoDepth);
  EXPECT_EQ(s.reason[3], RejectReason::kNoDepth);
  EXPECT_EQ(s.reason[4], RejectReason::kKept);
  // Depth range: z = 5 beyond max_depth_m 4.
  o.max_depth_m = 4.0;
  st = LiftFilter(o, &s);
  EXPECT_EQ(st.input, 2);
  EXPECT_EQ(s.reason[4], RejectReason::kNoDepth);
}

TEST(CorrespondenceFilters, LiftKeypointsBackProjectsTheNearestPixelsDepth) {
  Intrinsics K;
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(2.0f));
  depth.at<float>(100, 200) = 0.f;
  depth.at<float>(101, 300) = std::numeric_limits<float>::quiet_NaN();
  const std::vector<Eigen::Vector2f> px = {
      {319.5f, 239.5f}, {200.2f, 99.8f}, {299.6f, 100.6f}, {-3.f, 10.f}, {10.4f, 20.f}};
  const std::vector<Eigen::Vector3d> p = LiftKeypoints(depth, K, px);
  ASSERT_EQ(p.size(), px.size());
  EXPECT_NEAR((p[0] - Eigen::Vector3d(0, 0, 2)).norm(), 0.0, 1e-12);
  EXPECT_FALSE(p[1].allFinite());                           // depth 0 at the nearest pixel (200, 100)
  EXPECT_FALSE(p[2].allFinite());                           // NaN at (300, 101)
  EXPECT_FALSE(p[3].allFinite());                           // outside
  EXPECT_NEAR(p[4].x(), (10.4 - K.cx) / K.fx * 2.0, 1e-6);  // sub-pixel position, nearest pixel's depth
  EXPECT_THROW(LiftKeypoints(cv::Mat(4, 4, CV_16U), K, px), InputError);
}

TEST(CorrespondenceFilters, DistanceFilterRemovesTheOutlier) {
  const Rigid3d T = SomeMotion(1.0, {0.04, -0.01, 0.03});
  CorrespondenceSet s = RigidSet(40, T, {7, 21}, 0.6, 2);
  const FilterStats st = DistanceFilter(DistanceFilterOptions{}, &s);
  EXPECT_EQ(st.rejected, 2);
  EXPECT_EQ(s.reason[7], RejectReason::kDistance);
  EXPECT_EQ(s.reason[21], RejectReason::kDistance);
  EXPECT_EQ(s.NumKept(), 38);
}

TEST(CorrespondenceFilters, DistanceFilterMedianCentreSurvivesWhereTheMeanFails) {
  // 10 true pairs moved by 5 cm, 4 wrong ones by 50 cm: the mean (17.9 cm) is more than 10 cm from
  // the true pairs, so the paper's mean rule rejects them; the median rule keeps exactly them.
  CorrespondenceSet base = EmptySet(14);
  for (int i = 0; i < 14; ++i) {
    base.point_s[i] = {0.1 * i, 0, 2};
    base.point_t[i] = base.point_s[i] + Eigen::Vector3d(i < 10 ? 0.05 : 0.5, 0, 0);
  }
  CorrespondenceSet mean = base, median = base;
  DistanceFilterOptions o;
  o.centre = CentreEstimate::kMean;
  DistanceFilter(o, &mean);
  EXPECT_EQ(mean.reason[0], RejectReason::kDistance);
  o.centre = CentreEstimate::kMedian;
  DistanceFilter(o, &median);
  EXPECT_EQ(median.NumKept(), 10);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(median.reason[i], RejectReason::kKept);
}

TEST(CorrespondenceFilters, RigidDistanceFilterIsInvariantToLargeRotations) {
  // 30 degrees: |p_t - p_s| varies by ~1 m over the set, pairwise distances do not.
  const Rigid3d T = SomeMotion(30.0, {0.5, 0.1, -0.2});
  const std::vector<int> bad = {3, 17, 40};
  CorrespondenceSet s = RigidSet(60, T, bad, 0.5, 3);
  CorrespondenceSet paper = s;
  const FilterStats st = RigidDistanceFilter(RigidDistanceFilterOptions{}, 99, &s);
  EXPECT_EQ(st.rejected, 3);
  for (int i : bad) EXPECT_EQ(s.reason[i], RejectReason::kRigidDistance) << i;
  // The paper's distance filter is not invariant: it rejects true pairs here.
  DistanceFilter(DistanceFilterOptions{}, &paper);
  int true_rejected = 0;
  for (int i = 0; i < 60; ++i)
    if (std::find(bad.begin(), bad.end(), i) == bad.end()) true_rejected += paper.reason[i] != RejectReason::kKept;
  EXPECT_GT(true_rejected, 5);
}

TEST(CorrespondenceFilters, RigidDistanceFilterSampledPartnersAt30PercentOutliers) {
  const Rigid3d T = SomeMotion(5.0, {0.1, 0, 0.05});
  std::vector<int> bad;
  for (int i = 0; i < 600; i += 3) bad.push_back(i);  // 200 of 600 (33%)
  CorrespondenceSet s = RigidSet(600, T, bad, 0.5, 4, 0.003);
  RigidDistanceFilter(RigidDistanceFilterOptions{}, 5, &s);
  int true_kept = 0, wrong_kept = 0;
  for (int i = 0; i < 600; ++i) (i % 3 ? true_kept : wrong_kept) += s.reason[i] == RejectReason::kKept;
  EXPECT_GE(true_kept, 390);
  EXPECT_LE(wrong_kept, 4);
  // Deterministic for a seed.
  CorrespondenceSet again = RigidSet(600, T, bad, 0.5, 4, 0.003);
  RigidDistanceFilter(RigidDistanceFilterOptions{}, 5, &again);
  EXPECT_EQ(again.reason, s.reason);
}

TEST(CorrespondenceFilters, AreaFilterRemovesOutliersWithRandomAndNearestTriangles) {
  const Rigid3d T = SomeMotion(10.0, {0.2, 0.05, 0.1});
  const std::vector<int> bad = {0, 9, 33, 34, 70};
  for (TriangleSelection sel : {TriangleSelection::kRandom, TriangleSelection::kNearest}) {
    CorrespondenceSet s = RigidSet(100, T, bad, 0.4, 6);
    AreaFilterOptions o;
    o.selection = sel;
    const FilterStats st = AreaFilter(o, 8, &s);
    EXPECT_EQ(st.rejected, 5) << ToString(sel);
    for (int i : bad) EXPECT_EQ(s.reason[i], RejectReason::kArea) << ToString(sel) << " " << i;
  }
}

TEST(CorrespondenceFilters, AreaFilterPaperThresholdOnlySuitsNoiseFreeData) {
  const Rigid3d T = SomeMotion(3.0, {0.05, 0, 0});
  AreaFilterOptions paper;
  paper.relative_tolerance = 0.0;  // 0.25 cm^2 absolute only
  paper.selection = TriangleSelection::kNearest;
  CorrespondenceSet exact = RigidSet(200, T, {}, 0.0, 7);
  AreaFilter(paper, 1, &exact);
  EXPECT_EQ(exact.NumKept(), 200);
  // 5 mm noise: most true pairs fail the absolute 0.25 cm^2; the default relative rule keeps them.
  CorrespondenceSet noisy = RigidSet(200, T, {}, 0.0, 7, 0.005);
  CorrespondenceSet noisy_default = noisy;
  AreaFilter(paper, 1, &noisy);
  EXPECT_LT(noisy.NumKept(), 100);
  AreaFilter(AreaFilterOptions{}, 1, &noisy_default);
  EXPECT_GE(noisy_default.NumKept(), 196);
}

TEST(CorrespondenceFilters, CurvatureIsZeroOnPlanesAndPositiveOnSpheresAndEdges) {
  Intrinsics K;
  cv::Mat depth(480, 640, CV_32F);
  // Tilted plane z = 1.5 + 0.3 x (camera frame) on the left half, a sphere of radius 0.05 m
  // centred at (0.3, 0, 1.2) on the right half, background plane z = 1.5 elsewhere.
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      const double x = (u - K.cx) / K.fx, y = (v - K.cy) / K.fy;
      double z = 1.5;
      if (u < 320) z = 1.5 / (1.0 - 0.3 * x);  // ray (x, y, 1) z on the plane z = 1.5 + 0.3 X
      const Eigen::Vector3d d(x, y, 1), c(0.3, 0, 1.2);
      const double b = d.dot(c), a = d.squaredNorm(), disc = b * b - a * (c.squaredNorm() - 0.05 * 0.05);
      if (u >= 320 && disc >= 0) z = (b - std::sqrt(disc)) / a;
      depth.at<float>(v, u) = static_cast<float>(z);
    }
  }
  const Eigen::Vector2d sphere_px = K.Project(Eigen::Vector3d(0.3, 0, 1.15));
  const std::vector<Eigen::Vector2f> px = {{100, 100}, {500, 400}, sphere_px.cast<float>(), {320, 240}};
  CurvatureFilterOptions o;
  o.radius_m = 0.02;  // the formulas below assume r < R
  const std::vector<float> c = ComputeKeypointCurvatures(depth, K, px, o);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_LT(c[0], 1e-4);  // tilted plane
  EXPECT_LT(c[1], 1e-4);  // background plane
  // Sphere cap (R = 0.05) seen with r = 0.02: sagitta variance r^4 / (48 R^2) over in-plane
  // variances r^2 / 4 gives r^2 / (24 R^2) = 0.0067.
  EXPECT_NEAR(c[2], 0.02 * 0.02 / (24 * 0.05 * 0.05), 0.0015);
  // Crease of 16.7 deg through the keypoint: sin^2(phi/2) (1/4 - 16/(9 pi^2)) / (1/2) = 0.0030.
  const double half = 0.5 * std::atan(0.3);
  EXPECT_NEAR(c[3], std::pow(std::sin(half), 2) * (0.25 - 16.0 / (9 * M_PI * M_PI)) / 0.5, 0.001);
  // Invalid centre pixel and outside pixels: undefined.
  depth.at<float>(100, 100) = 0.f;
  const std::vector<float> u = ComputeKeypointCurvatures(depth, K, {{100, 100}, {-5, 3}}, o);
  EXPECT_TRUE(std::isnan(u[0]));
  EXPECT_TRUE(std::isnan(u[1]));
}

TEST(CorrespondenceFilters, CurvatureWorkIsBoundedByTheSampleGrid) {
  // Very near surface (0.2 m): the 0.02 m window is 53 px wide but only 11 x 11 samples are
  // read; the result on a plane stays exact and min_neighbors applies to the samples.
  Intrinsics K;
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(0.2f));
  CurvatureFilterOptions o;
  o.radius_m = 0.02;
  o.min_neighbors = 122;  // more than 11 x 11 samples: must be undefined
  EXPECT_TRUE(std::isnan(ComputeKeypointCurvatures(depth, K, {{320, 240}}, o)[0]));
  o.min_neighbors = 60;  // the disc of radius r inside the 11 x 11 grid holds ~80 samples
  const float c = ComputeKeypointCurvatures(depth, K, {{320, 240}}, o)[0];
  EXPECT_FALSE(std::isnan(c));
  EXPECT_LT(c, 1e-6);
}

TEST(CorrespondenceFilters, CurvatureFilterRule) {
  CorrespondenceSet s = EmptySet(4);
  s.curvature_s = {0.01f, 0.01f, 0.2f, std::numeric_limits<float>::quiet_NaN()};
  s.curvature_t = {0.03f, 0.15f, 0.21f, 0.1f};
  CurvatureFilterOptions o;
  FilterStats st = CurvatureFilter(o, &s);
  EXPECT_EQ(st.rejected, 1);
  EXPECT_EQ(s.reason[1], RejectReason::kCurvature);
  EXPECT_EQ(s.reason[3], RejectReason::kKept);  // undefined: kept by default
  o.reject_undefined = true;
  CurvatureFilter(o, &s);
  EXPECT_EQ(s.reason[3], RejectReason::kCurvature);
}

// Keys are relative to the options struct; the chain (and the stage) add their sections.
TEST(CorrespondenceFilters, OptionChecksNameTheKey) {
  auto key_of = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const ConfigError& e) {
      return e.key();
    }
    return "";
  };
  AngleFilterOptions a;
  a.threshold_deg = -1;
  EXPECT_EQ(key_of([&] { a.Check(); }), "threshold_deg");
  DistanceFilterOptions d;
  d.max_iterations = 0;
  EXPECT_EQ(key_of([&] { d.Check(); }), "max_iterations");
  RigidDistanceFilterOptions r;
  r.min_agree_fraction = 1.5;
  EXPECT_EQ(key_of([&] { r.Check(); }), "min_agree_fraction");
  AreaFilterOptions ar;
  ar.max_bad_fraction = 1.0;
  EXPECT_EQ(key_of([&] { ar.Check(); }), "max_bad_fraction");
  CurvatureFilterOptions c;
  c.radius_m = 0;
  EXPECT_EQ(key_of([&] { c.Check(); }), "radius_m");
  LiftOptions l;
  l.min_depth_m = 2;
  l.max_depth_m = 1;
  EXPECT_EQ(key_of([&] { l.Check(); }), "max_depth_m");
  EXPECT_NO_THROW(AngleFilterOptions{}.Check());
  EXPECT_NO_THROW(AreaFilterOptions{}.Check());
}

TEST(CorrespondenceFilters, ReasonNamesRoundTrip) {
  for (int k = 0; k < kNumRejectReasons; ++k) {
    RejectReason r;
    ASSERT_TRUE(ParseRejectReason(ToString(static_cast<RejectReason>(k)), &r));
    EXPECT_EQ(static_cast<int>(r), k);
  }
  RejectReason r;
  EXPECT_FALSE(ParseRejectReason("bogus", &r));
  EXPECT_STREQ(ToString(RejectReason::kNoDepth), "no_depth");
}

TEST(CorrespondenceFilters, GatherRejectsOutOfRangeMatches) {
  const std::vector<Eigen::Vector2f> px = {{1, 2}, {3, 4}};
  const std::vector<Eigen::Vector3d> pts = {{0, 0, 1}, {0, 0, 2}};
  CorrespondenceSet s = GatherCorrespondences({{1, 0, 0.f}}, px, px, pts, {}, {}, {});
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s.pixel_s[0], px[1]);
  EXPECT_EQ(s.point_s[0], pts[1]);
  EXPECT_FALSE(s.point_t[0].allFinite());
  EXPECT_THROW(GatherCorrespondences({{2, 0, 0.f}}, px, px, {}, {}, {}, {}), InputError);
  EXPECT_THROW(GatherCorrespondences({{0, 0, 0.f}}, px, px, {pts[0]}, {}, {}, {}), InputError);
}

}  // namespace
}  // namespace recon
