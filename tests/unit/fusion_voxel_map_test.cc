// Voxel fusion and depth filtering on analytically rendered planes and boxes.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <tuple>

#include "pipeline/core/error.h"
#include "pipeline/fusion/depth_filter.h"
#include "pipeline/fusion/voxel_map.h"
#include "tests/unit/fusion_test_scenes.h"

namespace recon {
namespace {

using test_scenes::Box;
using test_scenes::LookAt;
using test_scenes::Plane;
using test_scenes::Render;
using test_scenes::Scene;
using test_scenes::SmallCamera;

// A tilted plane in front of the cameras (world z forward-ish at ~1.2 m).
Scene TiltedPlane() {
  Scene sc;
  sc.planes.push_back({Eigen::Vector3d(0.1, -0.2, -1.0).normalized(), -1.2});
  return sc;
}

Rigid3d PoseA() { return LookAt({0.05, -0.02, 0.0}, {0.0, 0.0, 1.3}, {0, -1, 0}); }
Rigid3d PoseB() { return LookAt({-0.25, 0.12, 0.1}, {0.05, 0.0, 1.25}, {0.1, -1, 0}); }

using Cell = std::tuple<long, long, long>;
Cell CellOf(const Eigen::Vector3d& p, double v) {
  return {static_cast<long>(std::floor(p.x() / v)), static_cast<long>(std::floor(p.y() / v)),
          static_cast<long>(std::floor(p.z() / v))};
}

TEST(FusionVoxelMap, OneFrameReproducesItsPointsWithinTheVoxel) {
  const Scene sc = TiltedPlane();
  const Intrinsics K = SmallCamera();
  const Rigid3d pose = PoseA();
  cv::Mat color, depth;
  Render(sc, pose, K, &color, &depth);

  VoxelFusionOptions opt;
  opt.voxel_size_m = 0.01;
  VoxelMap map(opt);
  const VoxelIntegrateStats st = map.Integrate(color, depth, K, pose);
  const PointCloud cloud = map.ExtractPoints();
  ASSERT_GT(cloud.size(), 1000u);
  EXPECT_EQ(st.points_integrated, st.filter.kept());
  EXPECT_EQ(cloud.size(), map.NumVoxels());

  std::map<Cell, size_t> fused;
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = cloud.points[i].cast<double>();
    EXPECT_LT(sc.planes[0].Distance(p), 1e-5) << "fused point " << i << " off the plane";
    EXPECT_TRUE(fused.emplace(CellOf(p, opt.voxel_size_m), i).second) << "two fused points in one voxel";
    // Colour: the plane's BGR comes out as RGB.
    EXPECT_EQ(cloud.colors_rgb[i][0], sc.plane_bgr[2]);
    EXPECT_EQ(cloud.colors_rgb[i][2], sc.plane_bgr[0]);
    // Normal: the plane normal, facing the camera.
    const Eigen::Vector3d n = cloud.normals[i].cast<double>();
    EXPECT_GT(std::abs(n.dot(sc.planes[0].normal)), 0.999);
    EXPECT_LT(n.dot(p - pose.translation), 0.0);
  }
  size_t checked = 0;
  const Eigen::Matrix3d R = pose.R();
  for (int v = 0; v < K.height; v += 3)
    for (int u = 0; u < K.width; u += 3) {
      const float z = depth.at<float>(v, u);
      if (z == 0) continue;
      const Eigen::Vector3d p = R * K.Backproject(u, v, z) + pose.translation;
      auto it = fused.find(CellOf(p, opt.voxel_size_m));
      ASSERT_NE(it, fused.end()) << "pixel " << u << "," << v << " has no fused point";
      EXPECT_LE((cloud.points[it->second].cast<double>() - p).norm(), std::sqrt(3.0) * opt.voxel_size_m);
      ++checked;
    }
  EXPECT_GT(checked, 5000u);
}

// Spread (standard deviation) and maximum of the fused points' distances to the plane.
std::pair<double, double> Spread(const PointCloud& cloud, const Plane& plane) {
  double s = 0, s2 = 0, mx = 0;
  for (const auto& p : cloud.points) {
    const double d = plane.normal.dot(p.cast<double>()) - plane.offset;
    s += d;
    s2 += d * d;
    mx = std::max(mx, std::abs(d));
  }
  const double n = static_cast<double>(cloud.size());
  return {std::sqrt(std::max(0.0, s2 / n - (s / n) * (s / n))), mx};
}

TEST(FusionVoxelMap, TwoFramesOfOneSurfaceFuseToOneLayer) {
  const Scene sc = TiltedPlane();
  const Intrinsics K = SmallCamera();
  cv::Mat ca, da, cb, db;
  Render(sc, PoseA(), K, &ca, &da, 0.0015, 11);
  Render(sc, PoseB(), K, &cb, &db, 0.0015, 12);

  VoxelMap map;
  map.Integrate(ca, da, K, PoseA());
  const size_t voxels_one = map.NumVoxels();
  map.Integrate(cb, db, K, PoseB());
  const auto [spread, max_dist] = Spread(map.ExtractPoints(), sc.planes[0]);
  EXPECT_LT(spread, 0.002) << "fused points should form one layer around the plane";
  EXPECT_LT(max_dist, 0.009);
  // The frames overlap mostly: far fewer than twice the voxels.
  EXPECT_LT(map.NumVoxels(), voxels_one * 17 / 10);

  // Control: a pose that is 3 cm off along the normal gives two layers, which the metric sees.
  Rigid3d wrong = PoseB();
  wrong.translation += 0.03 * sc.planes[0].normal;
  VoxelMap two;
  two.Integrate(ca, da, K, PoseA());
  two.Integrate(cb, db, K, wrong);
  EXPECT_GT(Spread(two.ExtractPoints(), sc.planes[0]).first, 0.008);
}

TEST(FusionVoxelMap, NearObservationsOutweighFarOnes) {
  // The same plane seen at 0.8 m without bias and at 3 m with a 6 mm depth bias: with 1/sigma^2
  // weights the fused plane stays near the precise near view.
  Scene sc;
  sc.planes.push_back({Eigen::Vector3d(0, 0, -1), -3.003});  // z = 3.003, not on a voxel border
  const Intrinsics K = SmallCamera();
  const Rigid3d near = LookAt({0, 0, 2.2}, {0, 0, 3}, {0, -1, 0});
  const Rigid3d far = LookAt({0, 0, 0}, {0, 0, 3}, {0, -1, 0});
  cv::Mat cn, dn, cf, df;
  Render(sc, near, K, &cn, &dn);
  Render(sc, far, K, &cf, &df);
  df.setTo(3.009, df > 0);
  auto fused_offset = [&](const VoxelFusionOptions& opt) {
    VoxelMap map(opt);
    map.Integrate(cn, dn, K, near);
    map.Integrate(cf, df, K, far);
    const PointCloud c = map.ExtractPoints();
    // Mean offset over the voxels the near view covers (|x|, |y| < 0.2 m).
    double s = 0;
    int n = 0;
    for (const auto& p : c.points)
      if (std::abs(p.x()) < 0.2 && std::abs(p.y()) < 0.2) {
        s += p.z() - 3.003;
        ++n;
      }
    return s / n;
  };
  VoxelFusionOptions weighted;
  weighted.depth_filter.max_depth_m = 4.0;
  VoxelFusionOptions uniform = weighted;
  uniform.noise.sigma_quadratic_per_m = 0.0;  // constant sigma: weight 1 for every pixel
  const double off_w = fused_offset(weighted), off_u = fused_offset(uniform);
  EXPECT_LT(off_w, 0.0005);
  EXPECT_GT(off_u, off_w * 2);
  EXPECT_LT(weighted.noise.Weight(3.0), weighted.noise.Weight(0.8) / 50);
}

// Far-range Kinect noise (sigma 14 mm at 3 m) spreads the wall over several voxel layers and
// makes the 6 cm neighbourhoods as thick as they are wide; the surface projection must still
// recognise the wall (the noise allowance of ProjectOntoLocalPlanes) and collapse it onto the
// surface (repeated fits: one fit centred on a noisy point leaves ~30 % of its offset, here a
// mean of 4.5 mm).
TEST(FusionVoxelMap, NoisyFarWallIsProjectedOntoOneLayer) {
  VoxelFusionOptions opt;
  const double z = 3.0, sigma = opt.noise.SigmaM(z);
  ASSERT_GT(sigma, opt.voxel_size_m);
  const test_scenes::NoisyWall wall = test_scenes::MakeNoisyWall(z, sigma, 10);
  VoxelMap map(opt);
  for (size_t i = 0; i < wall.poses.size(); ++i) map.Integrate(wall.colors[i], wall.depths[i], wall.K, wall.poses[i]);
  const PointCloud cloud = map.ExtractPoints();
  std::vector<double> d;
  for (const auto& p : cloud.points)
    if (std::abs(p.x()) < 1.0 && std::abs(p.y()) < 0.8) d.push_back(std::abs(wall.Behind(p)));
  ASSERT_GT(d.size(), 5000u);
  double sum = 0;
  for (double x : d) sum += x;
  std::sort(d.begin(), d.end());
  EXPECT_LT(sum / d.size(), 1.5e-3) << "mean distance to the wall, m";
  EXPECT_LT(d[d.size() * 95 / 100], 4e-3) << "95th percentile, m (raw voxel means spread over ~sigma)";
}

TEST(FusionVoxelMap, IdenticalOutputForOneAndTwoThreads) {
  Scene sc = TiltedPlane();
  sc.boxes.push_back({{-0.1, -0.1, 0.8}, {0.1, 0.05, 0.95}});
  const Intrinsics K = SmallCamera();
  std::vector<Rigid3d> poses = {PoseA(), PoseB(), LookAt({0.2, 0.1, -0.1}, {0, 0, 1}, {0, -1, 0})};
  std::vector<cv::Mat> colors(3), depths(3);
  for (int i = 0; i < 3; ++i) Render(sc, poses[i], K, &colors[i], &depths[i], 0.002, 100 + i);

  auto run = [&](int threads) {
    omp_set_num_threads(threads);
    VoxelFusionOptions opt;
    opt.outlier_removal.enabled = true;
    VoxelMap map(opt);
    for (int i = 0; i < 3; ++i) map.Integrate(colors[i], depths[i], K, poses[i]);
    return map.ExtractPoints();
  };
  const int saved = omp_get_max_threads();
  const PointCloud a = run(1), b = run(2);
  omp_set_num_threads(saved);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 1000u);
  EXPECT_EQ(0, std::memcmp(a.points.data(), b.points.data(), a.size() * sizeof(Eigen::Vector3f)));
  EXPECT_EQ(0, std::memcmp(a.normals.data(), b.normals.data(), a.size() * sizeof(Eigen::Vector3f)));
  EXPECT_EQ(0, std::memcmp(a.colors_rgb.data(), b.colors_rgb.data(), a.size() * 3));
}

TEST(FusionDepthFilter, DropsBothSidesOfADepthStepAndOutOfRangePixels) {
  cv::Mat depth(40, 60, CV_32FC1, cv::Scalar(1.0f));
  depth.colRange(30, 60).setTo(2.0f);
  depth.at<float>(5, 5) = 9.0f;   // beyond max_depth_m
  depth.at<float>(6, 10) = 0.0f;  // invalid: not an edge for its neighbours
  DepthFilterOptions opt;
  DepthFilterStats st;
  const cv::Mat out = FilterDepth(depth, opt, &st);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const bool at_step = (u == 29 || u == 30);
      const bool removed = out.at<float>(v, u) == 0.0f;
      const bool special = (v == 5 && u == 5) || (v == 6 && u == 10);
      if (special) continue;
      EXPECT_EQ(removed, at_step) << "pixel " << u << "," << v;
    }
  EXPECT_EQ(out.at<float>(5, 5), 0.0f);
  EXPECT_EQ(st.dropped_range, 1u);
  EXPECT_EQ(st.dropped_edge, 2u * 40u);
  EXPECT_EQ(st.valid_in, 40u * 60u - 1u);
  // A gentle slope (0.5 % of z per pixel) is not an edge.
  cv::Mat slope(10, 10, CV_32FC1);
  for (int u = 0; u < 10; ++u) slope.col(u).setTo(1.0f + 0.005f * u);
  DepthFilterStats st2;
  FilterDepth(slope, opt, &st2);
  EXPECT_EQ(st2.dropped_edge, 0u);
}

TEST(FusionVoxelMap, EdgeFilterRemovesFlyingPixels) {
  // A box in front of a wall; pixels on the box silhouette get depths halfway to the wall (the
  // "flying pixels" of real sensors). With the filter no fused point floats between the surfaces.
  Scene sc;
  sc.planes.push_back({Eigen::Vector3d(0, 0, -1), -2.0});
  sc.boxes.push_back({{-0.2, -0.15, 1.0}, {0.2, 0.15, 1.3}});
  const Intrinsics K = SmallCamera();
  const Rigid3d pose = LookAt({0.02, 0.01, 0}, {0, 0, 2}, {0, -1, 0});
  cv::Mat color, depth;
  Render(sc, pose, K, &color, &depth);
  cv::Mat flying = depth.clone();
  int injected = 0;
  for (int v = 1; v + 1 < K.height; ++v)
    for (int u = 1; u + 1 < K.width; ++u)
      if (depth.at<float>(v, u) < 1.5f && depth.at<float>(v, u + 1) > 1.5f) {
        flying.at<float>(v, u) = 0.5f * (depth.at<float>(v, u) + depth.at<float>(v, u + 1));
        ++injected;
      }
  ASSERT_GT(injected, 50);
  auto floating = [&](double jump_ratio) {
    VoxelFusionOptions opt;
    opt.depth_filter.edge_jump_ratio = jump_ratio;
    VoxelMap map(opt);
    map.Integrate(color, flying, K, pose);
    int n = 0;
    for (const auto& p : map.ExtractPoints().points) {
      const double d_wall = std::abs(p.z() - 2.0), d_box = sc.boxes[0].Sdf(p.cast<double>());
      if (d_wall > 0.01 && std::abs(d_box) > 0.01) ++n;
    }
    return n;
  };
  EXPECT_GT(floating(0.0), 20) << "without the filter the flying pixels are fused";
  EXPECT_EQ(floating(0.04), 0);
}

TEST(FusionVoxelMap, StatisticalOutlierRemovalDropsIsolatedPoints) {
  // A noisy surface sampled at about one point per voxel, plus isolated points.
  std::vector<Eigen::Vector3f> pts;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<float> jitter(-0.003f, 0.003f);
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) pts.emplace_back(0.01f * i + jitter(rng), 0.01f * j + jitter(rng), jitter(rng));
  const size_t grid = pts.size();
  for (int k = 0; k < 10; ++k) pts.emplace_back(0.1f * k, 0.3f, 0.1f + 0.017f * k);  // isolated
  OutlierRemovalOptions opt;
  const std::vector<size_t> kept = StatisticalOutlierInliers(pts, 0.01, opt);
  size_t kept_grid = 0;
  for (size_t i : kept) {
    EXPECT_LT(i, grid) << "isolated point " << i << " kept";
    ++kept_grid;
  }
  EXPECT_GT(kept_grid, grid * 95 / 100);
}

TEST(FusionVoxelMap, MemoryGrowsWithTheMapNotTheFrames) {
  const Scene sc = TiltedPlane();
  const Intrinsics K = SmallCamera();
  cv::Mat color, depth;
  Render(sc, PoseA(), K, &color, &depth, 0.001, 3);
  VoxelMap map;
  map.Integrate(color, depth, K, PoseA());
  const size_t voxels = map.NumVoxels(), bytes = map.MemoryBytes();
  for (int i = 0; i < 9; ++i) map.Integrate(color, depth, K, PoseA());
  EXPECT_EQ(map.NumVoxels(), voxels);
  EXPECT_EQ(map.MemoryBytes(), bytes);
  EXPECT_EQ(map.NumFrames(), 10u);
  EXPECT_GT(bytes, voxels * 56);  // at least one slot per voxel
}

TEST(FusionVoxelMap, RejectsBadOptionsAndFrames) {
  VoxelFusionOptions opt;
  opt.voxel_size_m = 0.0;
  try {
    VoxelMap map(opt);
    FAIL() << "voxel_size_m = 0 accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "voxel_size_m");
  }
  VoxelFusionOptions opt2;
  opt2.depth_filter.max_depth_m = 0.1;
  try {
    opt2.Check();
    FAIL() << "max_depth_m < min_depth_m accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "depth_filter.max_depth_m");
  }
  VoxelMap map;
  const Intrinsics K = SmallCamera();
  cv::Mat color(K.height, K.width, CV_8UC3), depth16(K.height, K.width, CV_16UC1);
  EXPECT_THROW(map.Integrate(color, depth16, K, Rigid3d()), InputError);
  cv::Mat small(10, 10, CV_32FC1, cv::Scalar(1.0f));
  EXPECT_THROW(map.Integrate(color, small, K, Rigid3d()), InputError);
}

// Laser maps: voxel means of bare points, min_observations, sorted by voxel index.
TEST(VoxelMeanPoints, MeansPerVoxelSortedAndThinned) {
  const std::vector<Eigen::Vector3f> pts = {
      {0.31f, 0.01f, 0.01f}, {0.33f, 0.03f, 0.05f}, {0.01f, 0.01f, 0.01f}, {-0.05f, 0.0f, 0.0f}};
  const PointCloud c = VoxelMeanPoints(pts, 0.1, 1);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_NEAR(c.points[0].x(), -0.05f, 1e-6);  // voxel x index -1 first
  EXPECT_NEAR(c.points[1].x(), 0.01f, 1e-6);
  EXPECT_NEAR(c.points[2].x(), 0.32f, 1e-6);  // mean of the two in voxel (3, 0, 0)
  EXPECT_NEAR(c.points[2].z(), 0.03f, 1e-6);
  EXPECT_EQ(c.normals.size(), 3u);
  EXPECT_EQ(c.colors_rgb.size(), 3u);
  const PointCloud thinned = VoxelMeanPoints(pts, 0.1, 2);
  ASSERT_EQ(thinned.size(), 1u);
  EXPECT_NEAR(thinned.points[0].y(), 0.02f, 1e-6);
  EXPECT_THROW(VoxelMeanPoints(pts, 0.0), ConfigError);
}

}  // namespace
}  // namespace recon
