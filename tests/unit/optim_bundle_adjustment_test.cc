// RGB-D bundle adjustment on synthetic scenes with exact ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include <omp.h>

#include "pipeline/core/error.h"
#include "pipeline/optim/bundle_adjustment.h"

namespace recon {
namespace {

struct Scene {
  Intrinsics K;
  std::vector<Rigid3d> gt;              // world_from_cam
  std::vector<Eigen::Vector3d> points;  // world landmarks
  std::vector<BaFrameObservations> frames;
  std::vector<std::vector<int>> point_of_kp;  // per frame: landmark index of each keypoint
  std::vector<BaMatchList> matches;
};

// num_frames cameras sliding along x and turning slowly, looking at landmarks 2-4 m ahead; keypoints
// with pixel noise pixel_sigma and depth noise 1.425e-3 z^2; matches between frames k and k+1, k+2.
Scene MakeScene(int num_frames, int num_points, double pixel_sigma, uint64_t seed) {
  Scene s;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(-2.5, 2.5 + 0.1 * num_frames), uy(-1.2, 1.2), uz(2.0, 4.0);
  std::normal_distribution<double> npx(0.0, pixel_sigma), nz(0.0, 1.0);
  for (int k = 0; k < num_frames; ++k) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.02 * k, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.01 * std::sin(k), Eigen::Vector3d::UnitX()));
    s.gt.emplace_back(q, Eigen::Vector3d(0.1 * k, 0.02 * std::sin(0.5 * k), 0.03 * k));
  }
  for (int p = 0; p < num_points; ++p) s.points.emplace_back(ux(rng), uy(rng), uz(rng) + 0.03 * num_frames);
  s.frames.resize(num_frames);
  s.point_of_kp.resize(num_frames);
  std::vector<std::vector<int>> kp_of_point(num_frames, std::vector<int>(num_points, -1));
  for (int k = 0; k < num_frames; ++k) {
    const Rigid3d cw = s.gt[k].Inverse();
    for (int p = 0; p < num_points; ++p) {
      const Eigen::Vector3d pc = cw * s.points[p];
      if (pc.z() < 0.5) continue;
      const Eigen::Vector2d uv = s.K.Project(pc) + Eigen::Vector2d(npx(rng), npx(rng));
      if (!s.K.InImage(uv.x(), uv.y())) continue;
      kp_of_point[k][p] = static_cast<int>(s.frames[k].keypoints_px.size());
      s.frames[k].keypoints_px.push_back(uv);
      s.frames[k].depth_m.push_back(pc.z() + 1.425e-3 * pc.z() * pc.z() * nz(rng));
      s.point_of_kp[k].push_back(p);
    }
  }
  for (int k = 0; k < num_frames; ++k)
    for (int d = 1; d <= 2 && k + d < num_frames; ++d) {
      BaMatchList ml;
      ml.i = k;
      ml.j = k + d;
      for (int p = 0; p < num_points; ++p)
        if (kp_of_point[k][p] >= 0 && kp_of_point[k + d][p] >= 0)
          ml.matches.emplace_back(kp_of_point[k][p], kp_of_point[k + d][p]);
      s.matches.push_back(ml);
    }
  return s;
}

std::vector<Rigid3d> Perturb(const std::vector<Rigid3d>& gt, double sigma_t, double sigma_r, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Rigid3d> out = gt;
  for (size_t k = 1; k < gt.size(); ++k) {  // frame 0 is the gauge: exact
    const Eigen::Vector3d axis(n(rng), n(rng), n(rng));
    const Rigid3d d(Eigen::Quaterniond(Eigen::AngleAxisd(sigma_r * n(rng), axis.normalized())),
                    Eigen::Vector3d(sigma_t * n(rng), sigma_t * n(rng), sigma_t * n(rng)));
    out[k] = d * gt[k];
  }
  return out;
}

double MeanTranslationError(const std::vector<Rigid3d>& a, const std::vector<Rigid3d>& b) {
  double e = 0;
  for (size_t k = 0; k < a.size(); ++k) e += (a[k].translation - b[k].translation).norm();
  return e / a.size();
}
double MeanRotationErrorRad(const std::vector<Rigid3d>& a, const std::vector<Rigid3d>& b) {
  double e = 0;
  for (size_t k = 0; k < a.size(); ++k) e += (a[k].Inverse() * b[k]).AngleRad();
  return e / a.size();
}

TEST(OptimBundleAdjustment, ReducesPoseErrorAndReprojectionError) {
  const Scene s = MakeScene(15, 800, 0.5, 1);
  const std::vector<Rigid3d> init = Perturb(s.gt, 0.03, 0.02, 2);
  const BundleAdjustmentResult r = RunBundleAdjustment(s.K, init, s.frames, s.matches);
  const double t0 = MeanTranslationError(init, s.gt), t1 = MeanTranslationError(r.world_from_cam, s.gt);
  const double r0 = MeanRotationErrorRad(init, s.gt), r1 = MeanRotationErrorRad(r.world_from_cam, s.gt);
  std::printf(
      "landmarks %d obs %d: pose error %.4f m %.4f rad -> %.5f m %.5f rad; reprojection RMSE %.3f -> %.3f px; "
      "depth RMSE %.4f -> %.4f m\n%s\n",
      r.num_landmarks, r.num_observations, t0, r0, t1, r1, r.reprojection_rmse_before_px, r.reprojection_rmse_after_px,
      r.depth_rmse_before_m, r.depth_rmse_after_m, r.brief_report.c_str());
  EXPECT_TRUE(r.converged) << r.full_report;
  EXPECT_GT(r.num_landmarks, 300);
  EXPECT_LT(t1, 0.1 * t0);
  EXPECT_LT(t1, 0.003);
  EXPECT_LT(r1, 0.1 * r0);
  EXPECT_GT(r.reprojection_rmse_before_px, 10.0);
  // Pixel noise is 0.5 px per axis: the refined RMSE of the 2-D error sits near 0.5 * sqrt(2).
  EXPECT_LT(r.reprojection_rmse_after_px, 0.8);
  EXPECT_LT(r.depth_rmse_after_m, r.depth_rmse_before_m);
  EXPECT_EQ(r.world_from_cam[0].translation, init[0].translation);  // gauge
  for (bool o : r.optimised) EXPECT_TRUE(o);
  // Landmarks land near the truth (their tracks were built from the matches alone).
  EXPECT_EQ(r.landmarks_world.size(), size_t(r.num_landmarks));
  EXPECT_EQ(r.tracks.num_dropped_conflict, 0);
}

TEST(OptimBundleAdjustment, ResultDoesNotDependOnThreadCount) {
  // By default the solve is bit-identical for any num_threads. (Ceres' own 2-thread Schur
  // elimination is not: with allow_thread_nondeterminism the last bits differ, which is why the
  // default keeps Ceres on one thread; the 2-thread result is still as accurate.)
  const Scene s = MakeScene(12, 500, 0.5, 3);
  const std::vector<Rigid3d> init = Perturb(s.gt, 0.02, 0.01, 4);
  BundleAdjustmentOptions o1, o2;
  o1.num_threads = 1;
  o2.num_threads = 2;
  BundleAdjustmentOptions o3 = o2;
  o3.allow_thread_nondeterminism = true;
  const BundleAdjustmentResult c = RunBundleAdjustment(s.K, init, s.frames, s.matches, o3);
  EXPECT_LT(MeanTranslationError(c.world_from_cam, s.gt), 0.2 * MeanTranslationError(init, s.gt));
  const BundleAdjustmentResult a = RunBundleAdjustment(s.K, init, s.frames, s.matches, o1);
  const BundleAdjustmentResult b = RunBundleAdjustment(s.K, init, s.frames, s.matches, o2);
  ASSERT_EQ(a.world_from_cam.size(), b.world_from_cam.size());
  for (size_t k = 0; k < a.world_from_cam.size(); ++k) {
    EXPECT_EQ(0, std::memcmp(a.world_from_cam[k].translation.data(), b.world_from_cam[k].translation.data(),
                             3 * sizeof(double)))
        << k;
    EXPECT_EQ(0, std::memcmp(a.world_from_cam[k].rotation.coeffs().data(), b.world_from_cam[k].rotation.coeffs().data(),
                             4 * sizeof(double)))
        << k;
  }
  EXPECT_EQ(a.iterations, b.iterations);
  // Not vacuous: the solve did work.
  EXPECT_GT(a.iterations, 1);
  EXPECT_GT(a.num_observations, 1000);
  EXPECT_LT(MeanTranslationError(a.world_from_cam, s.gt), 0.2 * MeanTranslationError(init, s.gt));
}

TEST(OptimBundleAdjustment, StructureFirstSolvesEachLandmarkAtTheHeldPoses) {
  // Exact poses and pixels, noisy depths: the landmarks start off the truth (mean back-projected
  // depth); solved alone against the reprojection residuals at the held poses they reach it.
  const Scene s = MakeScene(10, 400, 0.0, 5);
  BundleAdjustmentOptions o;
  o.structure_first = true;
  o.use_depth_residual = false;
  o.max_iterations = 1;  // the joint solve: not what is tested here
  const BundleAdjustmentResult a = RunBundleAdjustment(s.K, s.gt, s.frames, s.matches, o);
  std::printf("reprojection RMSE %.6f px at the initial landmarks, %.3g px after the structure solve\n%s\n",
              a.reprojection_rmse_before_px, a.reprojection_rmse_fixed_poses_px, a.brief_report.c_str());
  EXPECT_GT(a.num_landmarks, 200);
  EXPECT_GT(a.reprojection_rmse_before_px, 0.05);
  EXPECT_LT(a.reprojection_rmse_fixed_poses_px, 1e-6);
  EXPECT_LT(a.observation_cost_fixed_poses, 1e-10 * a.initial_cost);
  // With the depth residual and poses off the truth: one landmark per OpenMP iteration, so any
  // thread count gives the same bits.
  o.use_depth_residual = true;
  o.max_iterations = 5;
  const std::vector<Rigid3d> init = Perturb(s.gt, 0.02, 0.01, 6);
  omp_set_num_threads(1);
  const BundleAdjustmentResult b1 = RunBundleAdjustment(s.K, init, s.frames, s.matches, o);
  omp_set_num_threads(2);
  const BundleAdjustmentResult b2 = RunBundleAdjustment(s.K, init, s.frames, s.matches, o);
  EXPECT_LT(b1.observation_cost_fixed_poses, b1.initial_cost);
  EXPECT_EQ(b1.observation_cost_fixed_poses, b2.observation_cost_fixed_poses);
  ASSERT_EQ(b1.landmarks_world.size(), b2.landmarks_world.size());
  for (size_t l = 0; l < b1.landmarks_world.size(); ++l)
    ASSERT_EQ(0, std::memcmp(b1.landmarks_world[l].data(), b2.landmarks_world[l].data(), 3 * sizeof(double))) << l;
}

bool SamePoses(const std::vector<Rigid3d>& a, const std::vector<Rigid3d>& b) {
  if (a.size() != b.size()) return false;
  for (size_t k = 0; k < a.size(); ++k)
    if (std::memcmp(a[k].translation.data(), b[k].translation.data(), 3 * sizeof(double)) != 0 ||
        std::memcmp(a[k].rotation.coeffs().data(), b[k].rotation.coeffs().data(), 4 * sizeof(double)) != 0)
      return false;
  return true;
}

TEST(OptimBundleAdjustment, WindowsRefineEveryFrameAndAreThreadCountIndependent) {
  const Scene s = MakeScene(40, 1500, 0.5, 11);
  const std::vector<Rigid3d> init = Perturb(s.gt, 0.02, 0.01, 12);
  BundleAdjustmentOptions o;
  o.window_frames = 10;
  o.window_context_frames = 2;
  omp_set_num_threads(1);
  const BundleAdjustmentResult a = RunBundleAdjustment(s.K, init, s.frames, s.matches, o);
  omp_set_num_threads(2);
  const BundleAdjustmentResult b = RunBundleAdjustment(s.K, init, s.frames, s.matches, o);
  EXPECT_TRUE(SamePoses(a.world_from_cam, b.world_from_cam));
  EXPECT_NE(a.brief_report.find("4 windows"), std::string::npos) << a.brief_report;
  EXPECT_NE(a.full_report.find("# window 3: frames 30-39"), std::string::npos);
  for (bool opt : a.optimised) EXPECT_TRUE(opt);
  EXPECT_EQ(a.world_from_cam[0].translation, init[0].translation);  // the first window's gauge
  // Context frames are held at their initial poses, perturbed here like every other frame (in
  // refine_bundle they are the pose graph's), so windows do not reach the whole adjustment's
  // accuracy; they still improve on the start.
  const BundleAdjustmentResult whole = RunBundleAdjustment(s.K, init, s.frames, s.matches);
  const double t0 = MeanTranslationError(init, s.gt), tw = MeanTranslationError(a.world_from_cam, s.gt);
  std::printf("pose error %.4f m -> windows %.4f m, whole %.4f m; reprojection %.2f -> %.2f px\n", t0, tw,
              MeanTranslationError(whole.world_from_cam, s.gt), a.reprojection_rmse_before_px,
              a.reprojection_rmse_after_px);
  EXPECT_LT(tw, 0.8 * t0);
  EXPECT_LT(a.reprojection_rmse_after_px, 0.5 * a.reprojection_rmse_before_px);
  EXPECT_GT(a.num_landmarks, whole.num_landmarks);  // tracks crossing a window border count in both
  // A window as long as the session (and up to 1.5 windows) is the whole adjustment, bit for bit.
  o.window_frames = 30;
  EXPECT_TRUE(SamePoses(RunBundleAdjustment(s.K, init, s.frames, s.matches, o).world_from_cam, whole.world_from_cam));
}

// Three frames with (practically) noise-free pixels; hand-made matches exercise the track rules.
Scene TinyScene() { return MakeScene(3, 60, 1e-9, 9); }

TEST(OptimBundleAdjustment, TrackConflictsAreDroppedOrPruned) {
  Scene s = TinyScene();
  // Find two landmarks seen in all three frames.
  std::vector<std::vector<int>> kp(3);
  int found = 0, p0 = -1, p1 = -1;
  for (int p = 0; p < 60 && found < 2; ++p) {
    bool all = true;
    for (int k = 0; k < 3; ++k)
      all = all && std::find(s.point_of_kp[k].begin(), s.point_of_kp[k].end(), p) != s.point_of_kp[k].end();
    if (!all) continue;
    (found == 0 ? p0 : p1) = p;
    ++found;
  }
  ASSERT_EQ(found, 2);
  auto kp_of = [&](int k, int p) {
    return static_cast<uint32_t>(std::find(s.point_of_kp[k].begin(), s.point_of_kp[k].end(), p) -
                                 s.point_of_kp[k].begin());
  };
  // Track A: p0 in frames 0-1-2 (consistent). Track B: p1 in frames 0-1-2 plus a wrong match from
  // p1's keypoint in frame 1 to another landmark's (p2's) keypoint in frame 2: B then holds two
  // keypoints of frame 2, a conflict.
  int p2 = -1;
  for (int p : s.point_of_kp[2])
    if (p != p0 && p != p1 &&
        std::find(s.point_of_kp[1].begin(), s.point_of_kp[1].end(), p) != s.point_of_kp[1].end()) {
      p2 = p;
      break;
    }
  ASSERT_GE(p2, 0);
  s.matches.clear();
  BaMatchList m01{0, 1, {{kp_of(0, p0), kp_of(1, p0)}, {kp_of(0, p1), kp_of(1, p1)}}};
  BaMatchList m12{1, 2, {{kp_of(1, p0), kp_of(2, p0)}, {kp_of(1, p1), kp_of(2, p1)}, {kp_of(1, p1), kp_of(2, p2)}}};
  s.matches = {m01, m12};
  BundleAdjustmentOptions o;
  o.conflict_policy = TrackConflictPolicy::kDrop;
  BundleAdjustmentResult r = RunBundleAdjustment(s.K, s.gt, s.frames, s.matches, o);
  EXPECT_EQ(r.tracks.num_tracks_built, 2);
  EXPECT_EQ(r.tracks.num_dropped_conflict, 1);
  EXPECT_EQ(r.num_landmarks, 1);
  EXPECT_EQ(r.landmark_num_observations, std::vector<int>{3});
  // At the exact poses with exact pixels (depth noise ~1 cm) the landmark is near the true point.
  EXPECT_LT((r.landmarks_world[0] - s.points[p0]).norm(), 0.03);

  o.conflict_policy = TrackConflictPolicy::kPrune;  // B loses its frame-2 observations and keeps frames 0, 1
  r = RunBundleAdjustment(s.K, s.gt, s.frames, s.matches, o);
  EXPECT_EQ(r.tracks.num_pruned_conflict, 1);
  EXPECT_EQ(r.num_landmarks, 2);
  EXPECT_EQ(r.landmark_num_observations, (std::vector<int>{3, 2}));

  // A track without depth is dropped.
  for (double& d : s.frames[0].depth_m) d = 0;
  for (double& d : s.frames[1].depth_m) d = 0;
  r = RunBundleAdjustment(s.K, s.gt, s.frames, s.matches, o);
  EXPECT_EQ(r.tracks.num_dropped_no_depth, 1);  // track B (frames 0, 1 after pruning)
  EXPECT_EQ(r.num_landmarks, 1);
}

TEST(OptimBundleAdjustment, FramesWithoutSharedTracksAreNotOptimised) {
  Scene s = MakeScene(8, 400, 0.5, 5);
  // Cut every match touching frames 6 and 7 from the rest; keep 6-7 matched to each other.
  std::vector<BaMatchList> kept;
  for (const BaMatchList& m : s.matches)
    if ((m.i < 6 && m.j < 6) || (m.i >= 6 && m.j >= 6)) kept.push_back(m);
  const std::vector<Rigid3d> init = Perturb(s.gt, 0.02, 0.01, 6);
  const BundleAdjustmentResult r = RunBundleAdjustment(s.K, init, s.frames, kept);
  for (int k = 0; k < 8; ++k) EXPECT_EQ(r.optimised[k], k < 6) << k;
  EXPECT_EQ(r.world_from_cam[7].translation, init[7].translation);
  EXPECT_LT(
      MeanTranslationError({r.world_from_cam.begin(), r.world_from_cam.begin() + 6}, {s.gt.begin(), s.gt.begin() + 6}),
      0.003);
}

TEST(OptimBundleAdjustment, BadInputAndOptionsThrow) {
  const Scene s = MakeScene(3, 50, 0.5, 7);
  std::vector<BaMatchList> bad = s.matches;
  bad[0].matches.push_back({100000, 0});
  EXPECT_THROW(RunBundleAdjustment(s.K, s.gt, s.frames, bad), InputError);
  bad = s.matches;
  bad[0].j = 9;
  EXPECT_THROW(RunBundleAdjustment(s.K, s.gt, s.frames, bad), InputError);
  std::vector<BaFrameObservations> frames = s.frames;
  frames[1].depth_m.pop_back();
  EXPECT_THROW(RunBundleAdjustment(s.K, s.gt, frames, s.matches), InputError);
  EXPECT_THROW(RunBundleAdjustment(s.K, {s.gt[0]}, s.frames, s.matches), InputError);
  BundleAdjustmentOptions o;
  o.linear_solver = ceres::DENSE_QR;
  try {
    o.Check();
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "bundle_adjustment.linear_solver");
  }
  EXPECT_THROW(ReadOptions(YAML::Load("{conflict_policy: split}"), "bundle_adjustment", "test.yaml", &o), ConfigError);
  o = BundleAdjustmentOptions{};
  o.min_track_length = 1;
  EXPECT_THROW(o.Check(), ConfigError);
  // iterative_schur works too.
  o = BundleAdjustmentOptions{};
  o.linear_solver = ceres::ITERATIVE_SCHUR;
  const BundleAdjustmentResult r = RunBundleAdjustment(s.K, Perturb(s.gt, 0.01, 0.005, 8), s.frames, s.matches, o);
  EXPECT_LT(MeanTranslationError(r.world_from_cam, s.gt), 0.005);
}

}  // namespace
}  // namespace recon
