// TSDF integration and marching cubes on analytically rendered boxes and planes.
#include <gtest/gtest.h>
#include <omp.h>

#include <cstring>
#include <map>
#include <random>
#include <unordered_map>

#include "pipeline/core/error.h"
#include "pipeline/fusion/marching_cubes_table.h"
#include "pipeline/fusion/tsdf.h"
#include "tests/unit/fusion_test_scenes.h"

namespace recon {
namespace {

using test_scenes::Box;
using test_scenes::LookAt;
using test_scenes::Render;
using test_scenes::Scene;
using test_scenes::SmallCamera;

struct EdgeReport {
  size_t edges = 0;
  size_t not_two = 0;  // edges not shared by exactly two triangles
  long euler = 0;      // V - E + F
};

EdgeReport Edges(const TriangleMesh& m) {
  std::unordered_map<uint64_t, int> count;
  for (const auto& t : m.triangles)
    for (int j = 0; j < 3; ++j) {
      uint64_t a = static_cast<uint32_t>(t[j]), b = static_cast<uint32_t>(t[(j + 1) % 3]);
      if (a > b) std::swap(a, b);
      ++count[(a << 32) | b];
    }
  EdgeReport r;
  r.edges = count.size();
  for (const auto& [k, c] : count)
    if (c != 2) ++r.not_two;
  r.euler = static_cast<long>(m.vertices.size()) - static_cast<long>(r.edges) + static_cast<long>(m.triangles.size());
  return r;
}

// The triangles whose vertices are all within `dist` of the box, with their vertices re-indexed.
TriangleMesh NearBox(const TriangleMesh& m, const Box& box, double dist) {
  TriangleMesh out;
  std::vector<int32_t> remap(m.vertices.size(), -1);
  for (const auto& t : m.triangles) {
    bool near = true;
    for (int j = 0; j < 3; ++j) near = near && std::abs(box.Sdf(m.vertices[t[j]].cast<double>())) < dist;
    if (!near) continue;
    std::array<int32_t, 3> nt;
    for (int j = 0; j < 3; ++j) {
      int32_t& r = remap[t[j]];
      if (r < 0) {
        r = static_cast<int32_t>(out.vertices.size());
        out.vertices.push_back(m.vertices[t[j]]);
        out.normals.push_back(m.normals[t[j]]);
        out.colors_rgb.push_back(m.colors_rgb[t[j]]);
      }
      nt[j] = r;
    }
    out.triangles.push_back(nt);
  }
  return out;
}

// Box off the voxel grid, seen from the 8 corner directions and the 4 side directions.
struct BoxRig {
  Scene scene;
  Intrinsics K = SmallCamera();
  std::vector<Rigid3d> poses;
  std::vector<cv::Mat> colors, depths;
  BoxRig() {
    const Eigen::Vector3d c(0.013, -0.007, 0.004);
    scene.boxes.push_back({c - Eigen::Vector3d(0.15, 0.10, 0.12), c + Eigen::Vector3d(0.15, 0.10, 0.12)});
    // A room around it, so that rays passing the box end on a surface (free space is observed).
    for (int k = 0; k < 3; ++k)
      for (double s : {-1.0, 1.0}) {
        Eigen::Vector3d n = Eigen::Vector3d::Zero();
        n[k] = s;
        scene.planes.push_back({n, s * c[k] + 1.1});
      }
    std::vector<Eigen::Vector3d> dirs;
    for (int i = 0; i < 8; ++i) dirs.emplace_back(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
    dirs.emplace_back(1, 0.2, 0.1);
    dirs.emplace_back(-1, -0.1, 0.2);
    dirs.emplace_back(0.1, 1, -0.2);
    dirs.emplace_back(-0.2, -1, 0.1);
    for (const auto& d : dirs) {
      const Eigen::Vector3d eye = c + 0.9 * d.normalized();
      poses.push_back(LookAt(eye, c, Eigen::Vector3d(0, 0, 1)));
      cv::Mat col, dep;
      Render(scene, poses.back(), K, &col, &dep);
      colors.push_back(col);
      depths.push_back(dep);
    }
  }
};

TsdfOptions BoxOptions() {
  TsdfOptions o;
  o.voxel_size_m = 0.01;
  o.truncation_m = 0.04;
  // The renders are exact: no depth noise to allow for behind the surface.
  o.behind_full_weight_sigmas = 0.0;
  return o;
}

TEST(FusionTsdf, BoxGivesAClosedMeshOnTheSurface) {
  const BoxRig rig;
  TsdfVolume vol(BoxOptions());
  for (size_t i = 0; i < rig.poses.size(); ++i) {
    const TsdfIntegrateStats st = vol.Integrate(rig.colors[i], rig.depths[i], rig.K, rig.poses[i]);
    EXPECT_GT(st.blocks_touched, 10u);
  }
  const TriangleMesh full = vol.ExtractMesh();
  const Box& box = rig.scene.boxes[0];
  // The room's walls are separate (open) pieces more than a metre away.
  const TriangleMesh mesh = NearBox(full, box, 0.05);
  ASSERT_GT(mesh.triangles.size(), 1000u);
  EXPECT_GT(full.triangles.size(), mesh.triangles.size());
  const EdgeReport er = Edges(mesh);
  EXPECT_EQ(er.not_two, 0u) << "of " << er.edges << " edges";
  EXPECT_EQ(er.euler, 2) << "a closed mesh of a box is one sphere-like surface";

  const double half_voxel = 0.5 * vol.options().voxel_size_m;
  double worst = 0, sum = 0;
  size_t outward = 0;
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d p = mesh.vertices[i].cast<double>();
    const double d = box.Sdf(p);
    worst = std::max(worst, std::abs(d));
    sum += std::abs(d);
    // Outward normal of the box at p by finite differences of the box SDF.
    Eigen::Vector3d g;
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d e = Eigen::Vector3d::Zero();
      e[k] = 1e-4;
      g[k] = box.Sdf(p + e) - box.Sdf(p - e);
    }
    if (mesh.normals[i].cast<double>().dot(g) > 0) ++outward;
  }
  EXPECT_LT(worst, half_voxel) << "mean |d| " << sum / mesh.vertices.size();
  EXPECT_GT(outward, mesh.vertices.size() * 99 / 100) << "normals point to free space";
  // Colours: the box colour (BGR 200, 90, 30) as RGB.
  size_t right_colour = 0;
  for (const auto& c : mesh.colors_rgb)
    if (std::abs(c[0] - 30) <= 1 && std::abs(c[1] - 90) <= 1 && std::abs(c[2] - 200) <= 1) ++right_colour;
  EXPECT_GT(right_colour, mesh.vertices.size() * 99 / 100);
}

TEST(FusionTsdf, IdenticalMeshForOneAndTwoThreads) {
  const BoxRig rig;
  auto run = [&](int threads) {
    omp_set_num_threads(threads);
    TsdfVolume vol(BoxOptions());
    for (size_t i = 0; i < 6; ++i) {
      cv::Mat noisy = rig.depths[i].clone();
      std::mt19937_64 rng(1234 + i);
      std::normal_distribution<float> noise(0.0f, 0.002f);
      for (auto it = noisy.begin<float>(); it != noisy.end<float>(); ++it)
        if (*it > 0) *it += noise(rng);
      vol.Integrate(rig.colors[i], noisy, rig.K, rig.poses[i]);
    }
    return vol.ExtractMesh();
  };
  const int saved = omp_get_max_threads();
  const TriangleMesh a = run(1), b = run(2);
  omp_set_num_threads(saved);
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  ASSERT_GT(a.triangles.size(), 1000u);
  EXPECT_EQ(0, std::memcmp(a.vertices.data(), b.vertices.data(), a.vertices.size() * sizeof(Eigen::Vector3f)));
  EXPECT_EQ(0, std::memcmp(a.normals.data(), b.normals.data(), a.normals.size() * sizeof(Eigen::Vector3f)));
  EXPECT_EQ(0, std::memcmp(a.colors_rgb.data(), b.colors_rgb.data(), a.colors_rgb.size() * 3));
  EXPECT_EQ(0, std::memcmp(a.triangles.data(), b.triangles.data(), a.triangles.size() * 12));
}

TEST(FusionTsdf, PlaneDistanceFieldAndSurface) {
  Scene sc;
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, 0.1, -1.0).normalized();
  sc.planes.push_back({n, -1.1});
  const Intrinsics K = SmallCamera();
  const Rigid3d pose = LookAt({0, 0, 0}, {0, 0, 1}, {0, -1, 0});
  cv::Mat color, depth;
  Render(sc, pose, K, &color, &depth);
  TsdfOptions opt;
  TsdfVolume vol(opt);
  vol.Integrate(color, depth, K, pose);
  // On the ray through the image centre: the field is ~ the distance along the ray to the plane.
  const Eigen::Vector3d dir(0, 0, 1);
  const double hit = -1.1 / n.dot(dir);  // plane point on the optical axis
  for (double off : {-0.02, -0.01, 0.0, 0.01, 0.02}) {
    double sdf;
    ASSERT_TRUE(vol.SignedDistanceAt((hit - off) * dir, &sdf)) << off;
    EXPECT_NEAR(sdf, off, 0.0025) << "offset " << off;
  }
  double sdf;
  EXPECT_FALSE(vol.SignedDistanceAt(Eigen::Vector3d(0, 0, 0.3), &sdf)) << "free space near the camera is not allocated";
  const TriangleMesh mesh = vol.ExtractMesh();
  ASSERT_GT(mesh.vertices.size(), 1000u);
  double worst = 0;
  for (const auto& v : mesh.vertices) worst = std::max(worst, sc.planes[0].Distance(v.cast<double>()));
  EXPECT_LT(worst, 0.5 * opt.voxel_size_m);
  // An open surface: boundary edges exist, and all inner edges have two triangles.
  const EdgeReport er = Edges(mesh);
  EXPECT_GT(er.not_two, 0u);
  EXPECT_LT(er.not_two, er.edges / 10);
  // Memory accounting covers at least the blocks.
  EXPECT_GE(vol.MemoryBytes(), vol.NumBlocks() * 512 * 16);
}

// Far-range Kinect noise (sigma 14 mm at 3 m, a third of the truncation): the weight drop-off
// behind the surface must not push the surface away from the camera. Starting the drop-off at
// the surface (behind_full_weight_sigmas 0) biases it by ~sigma^2 / (2 max_behind_m), ~2.5 mm here.
TEST(FusionTsdf, NoisyFarWallIsNotPushedAwayFromTheCamera) {
  TsdfOptions opt;
  const double z = 3.0, sigma = opt.noise.SigmaM(z);
  ASSERT_GT(sigma, 0.3 * opt.truncation_m);
  const test_scenes::NoisyWall wall = test_scenes::MakeNoisyWall(z, sigma, 24);
  auto mean_behind = [&](const TsdfOptions& o) {
    TsdfVolume vol(o);
    for (size_t i = 0; i < wall.poses.size(); ++i) vol.Integrate(wall.colors[i], wall.depths[i], wall.K, wall.poses[i]);
    const TriangleMesh mesh = vol.ExtractMesh();
    double sum = 0;
    size_t n = 0;
    for (const auto& v : mesh.vertices)
      if (std::abs(v.x()) < 1.0 && std::abs(v.y()) < 0.8) {
        sum += wall.Behind(v);
        ++n;
      }
    EXPECT_GT(n, 5000u);
    return n ? sum / n : 1.0;
  };
  const double ours = mean_behind(opt);
  EXPECT_LT(std::abs(ours), 0.5e-3) << "mean signed offset of the mesh from the wall, m";
  TsdfOptions fixed = opt;
  fixed.behind_full_weight_sigmas = 0.0;
  EXPECT_GT(mean_behind(fixed), 1.5e-3) << "the bias this option removes";
}

// The case table on a random field: every level set inside a grid whose border is positive is
// closed, for all the ambiguous configurations a random field produces.
TEST(FusionMarchingCubesTable, RandomFieldsGiveClosedManifoldSurfaces) {
  const auto& table = fusion_internal::MarchingCubesTable();
  const int n = 14;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> val(-1.0f, 1.0f);
  std::vector<int> seen_cases(256, 0);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<float> f(n * n * n);
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          const bool border = x == 0 || y == 0 || z == 0 || x == n - 1 || y == n - 1 || z == n - 1;
          f[x + n * (y + n * z)] = border ? 1.0f : val(rng);
        }
    std::map<std::pair<long, int>, int> edge_vertex;  // (grid corner, axis) -> vertex
    int vertices = 0;
    std::vector<std::array<int, 3>> tris;
    for (int z = 0; z + 1 < n; ++z)
      for (int y = 0; y + 1 < n; ++y)
        for (int x = 0; x + 1 < n; ++x) {
          int mask = 0;
          for (int c = 0; c < 8; ++c)
            if (f[(x + (c & 1)) + n * ((y + ((c >> 1) & 1)) + n * (z + ((c >> 2) & 1)))] < 0) mask |= 1 << c;
          ++seen_cases[mask];
          const auto& mc = table.cases[mask];
          int centre[4] = {-1, -1, -1, -1};
          for (int t = 0; t < mc.num_triangles; ++t) {
            std::array<int, 3> tri;
            for (int j = 0; j < 3; ++j) {
              const int id = mc.triangles[t][j];
              if (id == fusion_internal::kCentroid) {
                int& cv = centre[mc.triangle_polygon[t]];
                if (cv < 0) cv = vertices++;
                tri[j] = cv;
                continue;
              }
              const int c0 = table.edge_corner[id];
              const long corner = (x + (c0 & 1)) + n * ((y + ((c0 >> 1) & 1)) + n * (z + ((c0 >> 2) & 1)));
              auto it = edge_vertex.emplace(std::make_pair(corner, int(table.edge_axis[id])), vertices);
              if (it.second) ++vertices;
              tri[j] = it.first->second;
            }
            tris.push_back(tri);
          }
        }
    std::map<std::pair<int, int>, int> count;
    std::map<std::pair<int, int>, int> directed;
    for (const auto& t : tris)
      for (int j = 0; j < 3; ++j) {
        const int a = t[j], b = t[(j + 1) % 3];
        ++count[{std::min(a, b), std::max(a, b)}];
        ++directed[{a, b}];
      }
    size_t bad = 0, bad_orientation = 0;
    for (const auto& [e, c] : count)
      if (c != 2) ++bad;
    for (const auto& [e, c] : directed)
      if (c != 1 || directed.count({e.second, e.first}) != 1) ++bad_orientation;
    EXPECT_EQ(bad, 0u) << "trial " << trial;
    EXPECT_EQ(bad_orientation, 0u) << "trial " << trial << ": neighbouring triangles must be consistently oriented";
  }
  int distinct = 0;
  for (int c : seen_cases) distinct += c > 0;
  EXPECT_GT(distinct, 200) << "the random fields exercise most of the 256 cases";
}

TEST(FusionTsdf, RejectsBadOptions) {
  TsdfOptions o;
  o.truncation_m = 0.01;  // < 2 voxels
  try {
    TsdfVolume v(o);
    FAIL() << "truncation below two voxels accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "truncation_m");
  }
  TsdfVolume v;
  const Intrinsics K = SmallCamera();
  cv::Mat color(K.height, K.width, CV_8UC3), depth(K.height, K.width, CV_64FC1);
  EXPECT_THROW(v.Integrate(color, depth, K, Rigid3d()), InputError);
}

}  // namespace
}  // namespace recon
