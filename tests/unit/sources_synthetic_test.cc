// Synthetic RGB-D sessions (sources/synthetic.h): exact geometry, pose consistency, presets,
// texture richness, seeded noise, trajectories and the TUM folder writer.
#include "pipeline/sources/synthetic.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <omp.h>

#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/sources/frame_source.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {
namespace fs = std::filesystem;

SyntheticOptions Opts(const std::string& preset, const std::string& trajectory, int n = 30) {
  SyntheticOptions o;
  o.preset = preset;
  o.trajectory = trajectory;
  o.num_frames = n;
  o.seed = 7;
  return o;
}

// Sessions are built once per (preset, trajectory) and shared by the tests (textures take ~0.2 s).
const SyntheticSession& Session(const std::string& preset, const std::string& trajectory) {
  static std::map<std::string, std::unique_ptr<SyntheticSession>> cache;
  std::unique_ptr<SyntheticSession>& s = cache[preset + "/" + trajectory];
  if (!s) s = std::make_unique<SyntheticSession>(Opts(preset, trajectory));
  return *s;
}

double Median(std::vector<float> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::vector<float> ValidDepths(const cv::Mat& depth) {
  std::vector<float> out;
  for (int r = 0; r < depth.rows; ++r)
    for (int c = 0; c < depth.cols; ++c)
      if (depth.at<float>(r, c) > 0) out.push_back(depth.at<float>(r, c));
  return out;
}

std::vector<std::string> DataLines(const fs::path& file) {
  std::ifstream in(file);
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#') out.push_back(line);
  return out;
}

TEST(SyntheticScene, RenderedDepthBackProjectsOntoTheSurface) {
  for (const char* preset : {"near", "middle", "far"}) {
    const SyntheticSession& s = Session(preset, "trail");
    const Intrinsics& K = s.options().intrinsics;
    std::mt19937 rng(3);
    int checked = 0;
    double worst = 0.0;
    for (int frame : {0, 17, 29}) {
      cv::Mat color, depth;
      s.RenderFrame(frame, &color, &depth);
      const Rigid3d& pose = s.trajectory()[size_t(frame)];
      for (int k = 0; k < 700; ++k) {
        const int u = int(rng() % unsigned(K.width)), v = int(rng() % unsigned(K.height));
        const float z = depth.at<float>(v, u);
        ASSERT_GT(z, 0.0f) << preset << " pixel " << u << "," << v << ": the room is closed, every ray hits";
        const Eigen::Vector3d p = pose * K.Backproject(u, v, z);
        worst = std::max(worst, s.scene().DistanceToSurface(p));
        // The general ray caster agrees with the renderer.
        SyntheticRayHit hit;
        const Eigen::Vector3d dir = pose.R() * K.Backproject(u, v, 1.0);
        ASSERT_TRUE(s.scene().Intersect(pose.translation, dir, 100.0, &hit));
        EXPECT_NEAR(hit.t, z, 1e-5) << preset << " pixel " << u << "," << v;
        EXPECT_LT(hit.normal.dot(dir), 0.0) << "normal faces the camera";
        ++checked;
      }
    }
    EXPECT_LT(worst, 1e-4) << preset;
    EXPECT_EQ(checked, 2100);
  }
}

TEST(SyntheticScene, DistanceToSurfaceAtKnownPoints) {
  const SyntheticScene& scene = Session("middle", "trail").scene();
  const Eigen::Vector3d lo = scene.room_min(), hi = scene.room_max();
  // Near the back wall (nothing stands there): the distance is the gap to it.
  const Eigen::Vector3d p(0.5 * (lo.x() + hi.x()), lo.y() + 0.07, 1.3);
  EXPECT_NEAR(scene.DistanceToSurface(p), 0.07, 1e-12);
  EXPECT_NEAR(scene.DistanceToSurface(Eigen::Vector3d(p.x(), lo.y() - 0.2, 1.3)), 0.2, 1e-12) << "outside the room";
  // On a box face centre, and just in front of it.
  ASSERT_FALSE(scene.boxes().empty());
  const SyntheticBox& b = scene.boxes()[0];
  const Eigen::Vector3d face = b.center + b.world_from_box * Eigen::Vector3d(b.half_extent.x(), 0, 0);
  EXPECT_LT(scene.DistanceToSurface(face), 1e-12);
  const Eigen::Vector3d out = b.center + b.world_from_box * Eigen::Vector3d(b.half_extent.x() + 0.004, 0, 0);
  EXPECT_LE(scene.DistanceToSurface(out), 0.004 + 1e-12);
  // A ray straight down from the camera anchor hits the floor (or a box top) at the reported distance.
  SyntheticRayHit hit;
  ASSERT_TRUE(scene.Intersect(Eigen::Vector3d(p.x(), p.y(), 1.3), Eigen::Vector3d(0, 0, -2.0), 10.0, &hit));
  EXPECT_NEAR(hit.t, 0.65, 1e-12);
  EXPECT_EQ(hit.surface, 4);  // room face 2 * z + negative side
  EXPECT_FALSE(scene.Intersect(Eigen::Vector3d(p.x(), p.y(), 1.3), Eigen::Vector3d(0, 0, -2.0), 0.5, &hit));
}

// Back-project a pixel of frame a, move it into frame b with the known poses, project: frame b's
// depth there (inverse depth interpolated bilinearly, exact on a plane) equals the predicted z.
TEST(SyntheticScene, SurfacePointsProjectConsistentlyBetweenFrames) {
  for (const char* traj : {"trail", "loop"}) {
    for (const char* preset : {"near", "far"}) {
      const SyntheticSession& s = Session(preset, traj);
      const Intrinsics& K = s.options().intrinsics;
      const int a = 3, b = 11;
      cv::Mat ca, da, cb, db;
      s.RenderFrame(a, &ca, &da);
      s.RenderFrame(b, &cb, &db);
      const Rigid3d b_from_a = s.trajectory()[b].Inverse() * s.trajectory()[a];
      ASSERT_GT(b_from_a.translation.norm(), 0.05) << "frames must differ";
      std::mt19937 rng(5);
      int consistent = 0, occluded = 0, inconsistent = 0, tried = 0;
      double worst = 0.0;
      for (int k = 0; k < 3000; ++k) {
        const int u = int(rng() % unsigned(K.width)), v = int(rng() % unsigned(K.height));
        const float z = da.at<float>(v, u);
        const Eigen::Vector3d pb = b_from_a * K.Backproject(u, v, z);
        const Eigen::Vector2d q = K.Project(pb);
        const int u0 = int(std::floor(q.x())), v0 = int(std::floor(q.y()));
        if (u0 < 1 || v0 < 1 || u0 + 2 >= K.width || v0 + 2 >= K.height) continue;
        // Use only 4x4 neighbourhoods on one plane (inverse depth affine in the pixel: all second
        // differences vanish); elsewhere the point sits on or next to an edge or crease.
        double inv[4][4];
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) inv[r][c] = 1.0 / db.at<float>(v0 - 1 + r, u0 - 1 + c);
        bool planar = true;
        const double tol = 1e-5 * inv[1][1];
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 2; ++c) {
            planar &= std::abs(inv[r][c] - 2 * inv[r][c + 1] + inv[r][c + 2]) < tol;
            planar &= std::abs(inv[c][r] - 2 * inv[c + 1][r] + inv[c + 2][r]) < tol;
          }
        planar &= std::abs(inv[1][1] + inv[2][2] - inv[1][2] - inv[2][1]) < tol;
        if (!planar) continue;
        const double i00 = inv[1][1], i01 = inv[1][2], i10 = inv[2][1], i11 = inv[2][2];
        ++tried;
        const double ax = q.x() - u0, ay = q.y() - v0;
        const double inv_b = (1 - ay) * ((1 - ax) * i00 + ax * i01) + ay * ((1 - ax) * i10 + ax * i11);
        const double zb = 1.0 / inv_b, err = zb - pb.z();
        if (std::abs(err) < 1e-3) {
          ++consistent;
          worst = std::max(worst, std::abs(err));
        } else if (err < 0) {
          ++occluded;  // something nearer covers the point in frame b
        } else {
          ++inconsistent;
        }
      }
      std::printf("[ info ] %s %s frames %d->%d: %d planar samples, %d consistent (worst %.1e m), %d occluded\n",
                  preset, traj, a, b, tried, consistent, worst, occluded);
      EXPECT_EQ(inconsistent, 0) << preset << " " << traj;
      EXPECT_GT(consistent, tried * 9 / 10) << preset << " " << traj << " occluded " << occluded;
      EXPECT_GT(tried, 1500) << preset << " " << traj;
      EXPECT_LT(worst, 1e-3);
    }
  }
}

TEST(SyntheticScene, PresetMedianDepthNearNominal) {
  // Every preset on its trail, plus the loop and stationary sessions the other tests build.
  const std::pair<const char*, const char*> sessions[] = {{"near", "trail"}, {"middle", "trail"},
                                                          {"far", "trail"},  {"near", "loop"},
                                                          {"far", "loop"},   {"middle", "stationary"}};
  for (const auto& [preset, traj] : sessions) {
    {
      const SyntheticSession& s = Session(preset, traj);
      const double nominal = SyntheticPresetDistanceM(preset);
      for (int frame : {0, 15, 29}) {
        cv::Mat color, depth;
        s.RenderFrame(frame, &color, &depth);
        const std::vector<float> z = ValidDepths(depth);
        ASSERT_EQ(z.size(), depth.total());
        const double med = Median(z);
        EXPECT_GT(med, 0.75 * nominal) << preset << " " << traj << " frame " << frame << " median " << med;
        EXPECT_LT(med, 1.25 * nominal) << preset << " " << traj << " frame " << frame << " median " << med;
        if (frame == 15)
          std::printf("[ info ] %s %s: median depth %.3f m (nominal %.1f)\n", preset, traj, med, nominal);
      }
    }
  }
}

TEST(SyntheticScene, TexturesAreRichForFeaturesAtEveryDistance) {
  auto sift = cv::SIFT::create();
  auto orb = cv::ORB::create(5000);
  for (const char* preset : {"near", "middle", "far"}) {
    cv::Mat color, depth, grey;
    Session(preset, "trail").RenderFrame(10, &color, &depth);
    cv::cvtColor(color, grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> k_sift, k_orb;
    sift->detect(grey, k_sift);
    orb->detect(grey, k_orb);
    EXPECT_GE(k_sift.size(), 300u) << preset;
    EXPECT_GE(k_orb.size(), 300u) << preset;
    // Spread over the image, not clustered in one spot: every quadrant has features.
    int quadrant[4] = {0, 0, 0, 0};
    for (const cv::KeyPoint& k : k_sift) ++quadrant[(k.pt.x > color.cols / 2) + 2 * (k.pt.y > color.rows / 2)];
    for (int q = 0; q < 4; ++q) EXPECT_GE(quadrant[q], 30) << preset << " quadrant " << q;
    std::printf("[ info ] %s: %zu SIFT, %zu ORB keypoints\n", preset, k_sift.size(), k_orb.size());
  }
}

TEST(SyntheticScene, RenderingIsDeterministicAndScenesDependOnTheSeed) {
  const SyntheticSession& s = Session("middle", "trail");
  cv::Mat c1, d1, c2, d2, c3, d3;
  s.RenderFrame(1, &c1, &d1);
  RenderFrame(s.options(), 1, &c2, &d2);  // standalone: builds its own scene
  EXPECT_EQ(cv::norm(c1, c2, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(d1, d2, cv::NORM_INF), 0.0);
  // Textures are generated in parallel: one thread gives the same scene.
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const SyntheticScene one_thread(MakeSceneOptions(s.options()));
  omp_set_num_threads(threads);
  one_thread.Render(s.trajectory()[1], s.options().intrinsics, &c2, &d2);
  EXPECT_EQ(cv::norm(c1, c2, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(d1, d2, cv::NORM_INF), 0.0);
  SyntheticOptions o = s.options();
  o.seed = 8;
  RenderFrame(o, 1, &c3, &d3);
  EXPECT_GT(cv::norm(c1, c3, cv::NORM_L1) / double(c1.total()), 10.0) << "another seed, another scene";
}

TEST(SyntheticNoise, SeededPerFrameAndFollowsTheSigmaModel) {
  SyntheticOptions o = Opts("middle", "stationary");
  const SyntheticSession& clean_session = Session("middle", "stationary");
  cv::Mat clean_c, clean_d;
  clean_session.RenderFrame(0, &clean_c, &clean_d);

  o.noise.enabled = true;
  auto noisy = [&](uint64_t frame_seed, cv::Mat* c, cv::Mat* d) {
    *c = clean_c.clone(), *d = clean_d.clone();
    ApplySyntheticNoise(o.noise, frame_seed, c, d);
  };
  cv::Mat c1, d1, c2, d2, c3, d3;
  noisy(SyntheticFrameSeed(7, 2), &c1, &d1);
  noisy(SyntheticFrameSeed(7, 2), &c2, &d2);
  noisy(SyntheticFrameSeed(8, 2), &c3, &d3);
  EXPECT_EQ(cv::norm(d1, d2, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(c1, c2, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(d1, d3, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(c1, c3, cv::NORM_INF), 0.0);
  EXPECT_NE(SyntheticFrameSeed(7, 2), SyntheticFrameSeed(7, 3));
  EXPECT_NE(SyntheticFrameSeed(7, 2), SyntheticFrameSeed(8, 2));

  // Residual statistics: sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2, holes at the configured rate.
  double sum2 = 0.0, sum_sigma2 = 0.0, csum2 = 0.0;
  long n = 0, holes = 0;
  for (int r = 0; r < d1.rows; ++r)
    for (int c = 0; c < d1.cols; ++c) {
      const float z = clean_d.at<float>(r, c), zn = d1.at<float>(r, c);
      if (zn == 0.0f) {
        ++holes;
        continue;
      }
      const double s = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
      sum2 += (zn - z) * double(zn - z), sum_sigma2 += s * s, ++n;
      for (int k = 0; k < 3; ++k) {
        const double e = double(c1.at<cv::Vec3b>(r, c)[k]) - clean_c.at<cv::Vec3b>(r, c)[k];
        csum2 += e * e;
      }
    }
  EXPECT_NEAR(std::sqrt(sum2 / sum_sigma2), 1.0, 0.03);
  const double hole_rate = double(holes) / double(d1.total());
  EXPECT_GT(hole_rate, 0.005 * 0.8);
  EXPECT_LT(hole_rate, 0.05) << "random holes plus edge holes";
  EXPECT_NEAR(std::sqrt(csum2 / (3.0 * n)), 2.0, 0.15);

  // Quantisation: with c = 0.00285 1/m the inverse depth takes values on a grid of step c.
  o.noise.depth_quantisation_per_m = 0.00285;
  noisy(1, &c1, &d1);
  for (int k = 0; k < 200; ++k) {
    const float z = d1.at<float>(240, 100 + k);
    if (z == 0.0f) continue;
    const double steps = 1.0 / (z * 0.00285);
    EXPECT_NEAR(steps, std::round(steps), 2e-3 * steps);
  }

  // A noisy session frame is the clean frame plus ApplySyntheticNoise with SyntheticFrameSeed.
  o.noise.depth_quantisation_per_m = 0.0;
  SyntheticOptions so = clean_session.options();
  so.noise = o.noise;
  const SyntheticSession session(so);
  cv::Mat a_c, a_d, b_c, b_d;
  session.RenderFrame(3, &a_c, &a_d);
  clean_session.RenderFrame(3, &b_c, &b_d);
  ApplySyntheticNoise(so.noise, SyntheticFrameSeed(so.seed, 3), &b_c, &b_d);
  EXPECT_EQ(cv::norm(a_d, b_d, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a_c, b_c, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a_d, clean_d, cv::NORM_INF), 0.0);
  // Disabled noise leaves frames untouched.
  o.noise.enabled = false;
  cv::Mat e_c = clean_c.clone(), e_d = clean_d.clone();
  ApplySyntheticNoise(o.noise, 1, &e_c, &e_d);
  EXPECT_EQ(cv::norm(e_d, clean_d, cv::NORM_INF), 0.0);
}

TEST(SyntheticTrajectory, LoopClosesTrailStepsStationaryStays) {
  SyntheticOptions o = Opts("middle", "loop", 90);
  o.step_m = 0.02, o.step_deg = 0.8;
  const std::vector<Rigid3d> loop = MakeTrajectory(o);
  ASSERT_EQ(loop.size(), 90u);
  const Rigid3d close = loop.back().Inverse() * loop.front();
  EXPECT_LT(close.translation.norm(), 1.2 * o.step_m);
  EXPECT_LT(close.AngleRad() * 180 / M_PI, 3.0 * o.step_deg);
  double max_dist = 0.0;
  for (const Rigid3d& p : loop) max_dist = std::max(max_dist, (p.translation - loop[0].translation).norm());
  EXPECT_NEAR(max_dist, 2.0 * 90 * 0.02 / (2 * M_PI), 0.01) << "a circle of circumference N * step";

  o.trajectory = "trail";
  const std::vector<Rigid3d> trail = MakeTrajectory(o);
  double sum_rot2 = 0.0;
  for (size_t i = 1; i < trail.size(); ++i) {
    const Rigid3d step = trail[i - 1].Inverse() * trail[i];
    EXPECT_NEAR((trail[i].translation - trail[i - 1].translation).norm(), o.step_m, 1e-9);
    EXPECT_NEAR(trail[i].translation.y(), trail[0].translation.y(), 1e-12) << "parallel to the wall";
    sum_rot2 += std::pow(step.AngleRad() * 180 / M_PI, 2);
  }
  EXPECT_NEAR(std::sqrt(sum_rot2 / (trail.size() - 1)), o.step_deg, 0.25 * o.step_deg);
  // The camera keeps facing the wall: optical axis within 15 deg of world +y.
  for (const Rigid3d& p : trail) EXPECT_GT(p.R().col(2).y(), std::cos(15 * M_PI / 180));

  o.trajectory = "stationary";
  const std::vector<Rigid3d> st = MakeTrajectory(o);
  for (const Rigid3d& p : st) EXPECT_EQ((p.ToMatrix() - st[0].ToMatrix()).norm(), 0.0);
  EXPECT_NEAR(st[0].translation.y(), -1.5, 1e-12) << "middle preset: 1.5 m from the wall";
}

// Keys are relative to the synthetic section (as in the job file: camera, noise).
TEST(SyntheticOptionsCheck, RejectsBadValuesNamingTheKey) {
  auto key_of = [](const SyntheticOptions& o) -> std::string {
    try {
      o.Check();
    } catch (const ConfigError& e) {
      return e.key();
    }
    return "";
  };
  SyntheticOptions o;
  EXPECT_EQ(key_of(o), "");
  o.preset = "closeup";
  EXPECT_EQ(key_of(o), "preset");
  o = {}, o.trajectory = "spiral";
  EXPECT_EQ(key_of(o), "trajectory");
  o = {}, o.num_frames = 0;
  EXPECT_EQ(key_of(o), "num_frames");
  o = {}, o.intrinsics.distortion[0] = 0.1;
  EXPECT_EQ(key_of(o), "camera.distortion");
  o = {}, o.intrinsics.fx = -1;
  EXPECT_EQ(key_of(o), "camera.fx");
  o = {}, o.fps = 0;
  EXPECT_EQ(key_of(o), "fps");
  o = {}, o.max_depth_m = 20;
  EXPECT_EQ(key_of(o), "max_depth_m");
  o = {}, o.trajectory = "loop", o.num_frames = 1000;
  EXPECT_EQ(key_of(o), "step_m");
  o = {}, o.noise.hole_fraction = 1.5;
  EXPECT_EQ(key_of(o), "noise.hole_fraction");
  o = {}, o.noise.color_sigma = -1;
  EXPECT_EQ(key_of(o), "noise.color_sigma");
  SyntheticSceneOptions so;
  so.texel_m = 0;
  EXPECT_THROW(so.Check(), ConfigError);
}

TEST(SyntheticWriter, WritesACompleteTumFolderThatParsesBack) {
  testing::TempDir tmp;
  const fs::path root(tmp.path());
  SyntheticOptions o = Opts("near", "trail", 12);
  o.noise.enabled = true;
  o.intrinsics.width = 320, o.intrinsics.height = 240;
  o.intrinsics.fx = o.intrinsics.fy = 262.5, o.intrinsics.cx = 159.5, o.intrinsics.cy = 119.5;
  const fs::path dir = root / "sub" / "near_trail";
  WriteSyntheticTumFolder(o, dir.string());

  size_t n_rgb = 0, n_depth = 0;
  for (const auto& e : fs::directory_iterator(dir / "rgb")) n_rgb += e.path().extension() == ".png";
  for (const auto& e : fs::directory_iterator(dir / "depth")) n_depth += e.path().extension() == ".png";
  EXPECT_EQ(n_rgb, 12u);
  EXPECT_EQ(n_depth, 12u);
  for (const auto& e : fs::directory_iterator(root / "sub"))
    EXPECT_EQ(e.path().filename(), "near_trail") << "no temporary folder left behind";

  const auto rgb = DataLines(dir / "rgb.txt"), depth = DataLines(dir / "depth.txt");
  const auto assoc = DataLines(dir / "associations.txt"), gt = DataLines(dir / "groundtruth.txt");
  ASSERT_EQ(rgb.size(), 12u);
  ASSERT_EQ(depth.size(), 12u);
  ASSERT_EQ(assoc.size(), 12u);
  ASSERT_EQ(gt.size(), 12u);
  const std::vector<Rigid3d> poses = MakeTrajectory(o);
  const SyntheticSession session(o);
  for (int i = 0; i < 12; ++i) {
    std::istringstream gs(gt[size_t(i)]);
    double t, tx, ty, tz, qx, qy, qz, qw;
    ASSERT_TRUE(gs >> t >> tx >> ty >> tz >> qx >> qy >> qz >> qw) << gt[size_t(i)];
    EXPECT_NEAR(t, 1000.0 + i / 30.0, 1e-6);
    EXPECT_NEAR(t, SyntheticTimestampNs(o, i) * 1e-9, 1e-9);
    const Rigid3d p(Eigen::Quaterniond(qw, qx, qy, qz), Eigen::Vector3d(tx, ty, tz));
    EXPECT_LT((p.translation - poses[size_t(i)].translation).norm(), 1e-8);
    EXPECT_LT((p.Inverse() * poses[size_t(i)]).AngleRad(), 1e-8);

    std::istringstream as(assoc[size_t(i)]);
    std::string ts_rgb, f_rgb, ts_depth, f_depth;
    ASSERT_TRUE(as >> ts_rgb >> f_rgb >> ts_depth >> f_depth);
    char stamp[64];
    std::snprintf(stamp, sizeof(stamp), "%.6f", t);
    EXPECT_EQ(ts_rgb, stamp);
    EXPECT_EQ(f_rgb, "rgb/" + ts_rgb + ".png");
    EXPECT_EQ(f_depth, "depth/" + ts_depth + ".png");
    EXPECT_EQ(rgb[size_t(i)], ts_rgb + " " + f_rgb);
    EXPECT_EQ(depth[size_t(i)], ts_depth + " " + f_depth);

    // Pixels equal the frame rendered alone (OpenMP order does not matter); depth to 0.1 mm.
    cv::Mat c, d;
    session.RenderFrame(i, &c, &d);
    const cv::Mat c_png = cv::imread((dir / f_rgb).string(), cv::IMREAD_COLOR);
    const cv::Mat d_png = cv::imread((dir / f_depth).string(), cv::IMREAD_ANYDEPTH);
    ASSERT_EQ(d_png.type(), CV_16UC1);
    EXPECT_EQ(cv::norm(c, c_png, cv::NORM_INF), 0.0);
    cv::Mat d_m;
    d_png.convertTo(d_m, CV_32F, 1.0 / 5000.0);
    EXPECT_LE(cv::norm(d, d_m, cv::NORM_INF), 1.0 / 10000.0 + 1e-6);
    EXPECT_EQ(cv::countNonZero(d_png), cv::countNonZero(d)) << "invalid stays 0";
  }
  std::ifstream intr(dir / "intrinsics.txt");
  std::string header;
  std::getline(intr, header);
  EXPECT_EQ(header, "# fx fy cx cy width height");
  double fx, fy, cx, cy;
  int w, h;
  ASSERT_TRUE(intr >> fx >> fy >> cx >> cy >> w >> h);
  EXPECT_EQ(fx, 262.5);
  EXPECT_EQ(fy, 262.5);
  EXPECT_EQ(cx, 159.5);
  EXPECT_EQ(cy, 119.5);
  EXPECT_EQ(w, 320);
  EXPECT_EQ(h, 240);

  // The project's TUM reader takes the folder as it is.
  const SessionSource src = OpenTumFolder(dir.string());
  ASSERT_EQ(src.frames.size(), 12u);
  ASSERT_TRUE(src.intrinsics.has_value());
  EXPECT_TRUE(*src.intrinsics == o.intrinsics);
  EXPECT_TRUE(src.has_ground_truth);
  EXPECT_EQ(src.depth_scale, 5000.0);
  for (int i = 0; i < 12; ++i) {
    const FrameRecord& f = src.frames[size_t(i)];
    EXPECT_EQ(f.timestamp_ns, SyntheticTimestampNs(o, i));
    ASSERT_TRUE(f.world_from_cam.has_value());
    EXPECT_LT((f.world_from_cam->translation - poses[size_t(i)].translation).norm(), 1e-8);
    cv::Mat c, d;
    session.RenderFrame(i, &c, &d);
    EXPECT_LE(cv::norm(LoadDepthMetres(f.depth_path, src.depth_scale), d, cv::NORM_INF), 1e-4 + 1e-6);
    EXPECT_EQ(cv::norm(LoadColor(f.color_path), c, cv::NORM_INF), 0.0);
  }

  // Same options again: nothing rewritten. Other options: replaced. A foreign folder: refused.
  const auto mtime = fs::last_write_time(dir / "groundtruth.txt");
  WriteSyntheticTumFolder(o, dir.string());
  EXPECT_EQ(fs::last_write_time(dir / "groundtruth.txt"), mtime);
  o.num_frames = 5;
  WriteSyntheticTumFolder(o, dir.string());
  EXPECT_EQ(DataLines(dir / "groundtruth.txt").size(), 5u);
  // A folder rendered by another renderer revision (same options) is rendered again.
  {
    std::string marker;
    {
      std::ifstream in(dir / "synthetic_options.txt");
      marker.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    const std::string rev = "renderer revision " + std::to_string(kSyntheticRendererRevision);
    ASSERT_NE(marker.find(rev), std::string::npos);
    marker.replace(marker.find(rev), rev.size(), "renderer revision 0");
    std::ofstream(dir / "synthetic_options.txt") << marker;
    std::ofstream(dir / "groundtruth.txt") << "# stale\n";
    WriteSyntheticTumFolder(o, dir.string());
    EXPECT_EQ(DataLines(dir / "groundtruth.txt").size(), 5u);
  }
  const fs::path foreign = root / "foreign";
  fs::create_directories(foreign);
  std::ofstream(foreign / "keep.txt") << "not ours\n";
  EXPECT_THROW(WriteSyntheticTumFolder(o, foreign.string()), InputError);
  EXPECT_TRUE(fs::exists(foreign / "keep.txt"));
}

}  // namespace
}  // namespace recon
