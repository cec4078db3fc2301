// Pose-graph optimisation on synthetic loops with exact ground truth (seed 001 scenarios (c) a trail
// that drifts and (d) a loop returning to old points, fixed by global relaxation).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/optim/pose_graph.h"

namespace recon {
namespace {

LoopOutlierRejection Rejection(const std::string& name) {
  for (const auto& [n, v] : LoopOutlierRejectionChoices().items)
    if (n == name) return v;
  ADD_FAILURE() << "no outlier rejection '" << name << "'";
  return LoopOutlierRejection::kNone;
}

using Matrix6d = Eigen::Matrix<double, 6, 6>;

Rigid3d AxisAngle(double angle_rad, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad, axis.normalized())), t);
}

// n poses on a circle of radius 2 m with a height wave and some roll/pitch, camera looking inwards.
std::vector<Rigid3d> CircleTrajectory(int n, int laps = 1) {
  std::vector<Rigid3d> poses;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * laps * k / n;
    const Eigen::Vector3d c(2.0 * std::cos(a), 0.3 * std::sin(3 * a), 2.0 * std::sin(a));
    const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(-a - M_PI / 2, Eigen::Vector3d::UnitY())) *
                                 Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * std::sin(2 * a), Eigen::Vector3d::UnitX()));
    poses.emplace_back(q, c);
  }
  return poses;
}

Rigid3d Relative(const std::vector<Rigid3d>& w, frame_id_t i, frame_id_t j) { return w[j].Inverse() * w[i]; }

Matrix6d Information(double sigma_t_m, double sigma_r_rad) {
  Matrix6d info = Matrix6d::Zero();
  info.diagonal() << Eigen::Vector3d::Constant(1 / (sigma_t_m * sigma_t_m)),
      Eigen::Vector3d::Constant(1 / (sigma_r_rad * sigma_r_rad));
  return info;
}

PoseGraphEdge MakeEdge(frame_id_t i, frame_id_t j, const Rigid3d& j_from_i, const Matrix6d& info,
                       PoseGraphEdge::Kind kind) {
  PoseGraphEdge e;
  e.i = i;
  e.j = j;
  e.j_from_i = j_from_i;
  e.information = info;
  e.kind = kind;
  return e;
}

// ATE RMSE (m) after the least-squares rigid alignment of est onto gt (TUM protocol, positions).
double Ate(const std::vector<Rigid3d>& est, const std::vector<Rigid3d>& gt, size_t count) {
  std::vector<Eigen::Vector3d> a, b;
  for (size_t k = 0; k < count; ++k) {
    a.push_back(est[k].translation);
    b.push_back(gt[k].translation);
  }
  const RigidFitResult fit = FitRigid(a, b);
  EXPECT_TRUE(fit.ok());
  return std::sqrt(fit.mse);
}

double MaxTranslationError(const std::vector<Rigid3d>& a, const std::vector<Rigid3d>& b) {
  double e = 0;
  for (size_t k = 0; k < a.size(); ++k) e = std::max(e, (a[k].translation - b[k].translation).norm());
  return e;
}

// Drifting odometry. Each step's measurement is the true relative pose times noise in camera j's
// frame (per-axis Gaussian translation sigma_t, rotation vector sigma_r: what the edge information
// says). With `biased`, a systematic yaw bias and a 1 % scale error are added as well (real visual
// odometry drifts that way, and its information is then overconfident). Returns the edges and the
// dead-reckoned poses.
struct DriftScenario {
  std::vector<Rigid3d> gt, odometry_poses;
  std::vector<PoseGraphEdge> odometry_edges;
};

constexpr double kOdoSigmaT = 0.004, kOdoSigmaR = 0.003;

Rigid3d RotationVector(const Eigen::Vector3d& w, const Eigen::Vector3d& t) {
  const double a = w.norm();
  return a > 0 ? AxisAngle(a, w / a, t) : Rigid3d(Eigen::Quaterniond::Identity(), t);
}

DriftScenario MakeDrift(int n, int laps, uint64_t seed, bool biased = true) {
  DriftScenario s;
  s.gt = CircleTrajectory(n, laps);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nt(0.0, kOdoSigmaT), nr(0.0, kOdoSigmaR);
  const Matrix6d info = Information(kOdoSigmaT, kOdoSigmaR);
  s.odometry_poses.push_back(s.gt[0]);
  for (int k = 0; k + 1 < n; ++k) {
    Rigid3d z = Relative(s.gt, k, k + 1);
    if (biased) {
      z.translation *= 1.01;
      z = AxisAngle(0.004, Eigen::Vector3d(0.2, 1, 0), Eigen::Vector3d::Zero()) * z;
    }
    Eigen::Vector3d w, t;
    for (int a = 0; a < 3; ++a) w[a] = nr(rng);
    for (int a = 0; a < 3; ++a) t[a] = nt(rng);
    z = RotationVector(w, t) * z;
    s.odometry_edges.push_back(MakeEdge(k, k + 1, z, info, PoseGraphEdge::kOdometry));
    s.odometry_poses.push_back(s.odometry_poses.back() * z.Inverse());
  }
  return s;
}

TEST(OptimPoseGraph, ExactLoopConvergesToGroundTruthFromPerturbedStart) {
  const int n = 40;
  const std::vector<Rigid3d> gt = CircleTrajectory(n);
  std::vector<PoseGraphEdge> edges;
  const Matrix6d info = Information(0.01, 0.01);
  for (int k = 0; k + 1 < n; ++k)
    edges.push_back(MakeEdge(k, k + 1, Relative(gt, k, k + 1), info, PoseGraphEdge::kOdometry));
  edges.push_back(MakeEdge(n - 1, 0, Relative(gt, n - 1, 0), info, PoseGraphEdge::kLoop));
  edges.push_back(MakeEdge(5, 25, Relative(gt, 5, 25), info, PoseGraphEdge::kLoop));

  std::mt19937_64 rng(7);
  std::normal_distribution<double> nt(0.0, 0.1), nr(0.0, 0.08);
  std::vector<Rigid3d> init = gt;
  for (int k = 1; k < n; ++k)
    init[k] = AxisAngle(std::abs(nr(rng)), Eigen::Vector3d(nr(rng), nr(rng), nr(rng)),
                        Eigen::Vector3d(nt(rng), nt(rng), nt(rng))) *
              gt[k];
  ASSERT_GT(MaxTranslationError(init, gt), 0.1);

  const PoseGraphResult r = OptimizePoseGraph(init, edges);
  EXPECT_TRUE(r.converged) << r.brief_report;
  EXPECT_LT(MaxTranslationError(r.world_from_cam, gt), 1e-6) << r.brief_report;
  for (int k = 0; k < n; ++k) EXPECT_LT((r.world_from_cam[k].Inverse() * gt[k]).AngleRad(), 1e-6) << k;
  // The first pose is the gauge: untouched.
  EXPECT_EQ(r.world_from_cam[0].translation, init[0].translation);
  EXPECT_LT(r.final_cost, 1e-12);
  EXPECT_GT(r.initial_cost, 1.0);
  for (const PoseGraphEdgeResult& e : r.edges) {
    EXPECT_TRUE(e.active);
    EXPECT_LT(e.chi2, 1e-9);
  }
  EXPECT_EQ(r.num_disconnected_frames, 0);
  EXPECT_FALSE(r.full_report.empty());
}

struct DriftRun {
  double ate_odometry, ate_optimised;
  PoseGraphResult result;
};

DriftRun RunDrift(const DriftScenario& s, std::vector<PoseGraphEdge> extra, const PoseGraphOptions& opt) {
  std::vector<PoseGraphEdge> edges = s.odometry_edges;
  edges.insert(edges.end(), extra.begin(), extra.end());
  DriftRun d;
  d.result = OptimizePoseGraph(s.odometry_poses, edges, opt);
  d.ate_odometry = Ate(s.odometry_poses, s.gt, s.gt.size());
  d.ate_optimised = Ate(d.result.world_from_cam, s.gt, s.gt.size());
  return d;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

TEST(OptimPoseGraph, ExactLoopEdgeRemovesMostOfTheOdometryDrift) {
  // 40 frames, one exact loop edge (39 -> 0). Six noise seeds per mode; the systematic drift is
  // what a loop closure removes, so the biased scenario must reach ATE <= 0.3x odometry (median).
  const int n = 40;
  for (const std::string mode : {"switchable", "prune", "none"}) {
    PoseGraphOptions opt;
    opt.outlier_rejection = Rejection(mode);
    std::vector<double> ratios;
    for (uint64_t seed = 1; seed <= 6; ++seed) {
      const DriftScenario s = MakeDrift(n, 1, seed);
      const PoseGraphEdge loop =
          MakeEdge(n - 1, 0, Relative(s.gt, n - 1, 0), Information(0.002, 0.002), PoseGraphEdge::kLoop);
      const DriftRun d = RunDrift(s, {loop}, opt);
      ratios.push_back(d.ate_optimised / d.ate_odometry);
      std::printf("[%s] seed %d: ATE odometry %.4f m, optimised %.4f m (ratio %.3f), loop switch %.3f\n", mode.c_str(),
                  int(seed), d.ate_odometry, d.ate_optimised, ratios.back(), d.result.edges.back().switch_value);
      EXPECT_GT(d.ate_odometry, 0.04) << "the scenario must drift";
      EXPECT_LE(ratios.back(), 0.4) << mode << " seed " << seed << "\n" << d.result.brief_report;
      EXPECT_TRUE(d.result.edges.back().active) << mode << " seed " << seed;
      EXPECT_TRUE(d.result.converged) << mode << " seed " << seed;
    }
    EXPECT_LE(Median(ratios), 0.3) << mode;
  }
  // Pure random-walk odometry (no bias): one loop cannot undo the random walk between its ends
  // (what is left is a random bridge), so only a reduction is required; the ratios are printed.
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    const DriftScenario s = MakeDrift(n, 1, seed, /*biased=*/false);
    const DriftRun d =
        RunDrift(s, {MakeEdge(n - 1, 0, Relative(s.gt, n - 1, 0), Information(0.002, 0.002), PoseGraphEdge::kLoop)},
                 PoseGraphOptions{});
    std::printf("[unbiased] seed %d: ATE odometry %.4f m, optimised %.4f m (ratio %.3f)\n", int(seed), d.ate_odometry,
                d.ate_optimised, d.ate_optimised / d.ate_odometry);
    EXPECT_LT(d.ate_optimised, d.ate_odometry) << seed;
    EXPECT_TRUE(d.result.edges.back().active) << seed;
  }
}

TEST(OptimPoseGraph, TwoLapsWithRevisitLoopsAndWrongLoopsBeatOdometry) {
  // Scenario (d): a second lap revisits the first; every 4th frame of lap 2 sees its lap-1 twin
  // (10 exact loops). Four more loop edges between random frames are wrong by 17-40 deg and
  // 0.5-1 m. All wrong ones must be rejected, at most one correct one lost (the odometry
  // information is overconfident against its bias, so a correct loop can look inconsistent).
  const int n = 80;
  for (const std::string mode : {"switchable", "prune"}) {
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      const DriftScenario s = MakeDrift(n, 2, seed);
      std::vector<PoseGraphEdge> loops;
      for (int k = 40; k < n; k += 4)
        loops.push_back(
            MakeEdge(k - 40, k, Relative(s.gt, k - 40, k), Information(0.003, 0.003), PoseGraphEdge::kLoop));
      std::mt19937_64 rng(seed);
      std::uniform_int_distribution<int> frame(0, n - 1);
      for (int added = 0; added < 4;) {
        const int i = frame(rng), j = frame(rng);
        if (std::abs(i - j) < 5) continue;
        const Rigid3d off =
            AxisAngle(0.3 + 0.13 * added, Eigen::Vector3d(0.3, 1, 0.2 * added), Eigen::Vector3d(0.3 * added, 0.5, 0.2));
        loops.push_back(MakeEdge(i, j, off * Relative(s.gt, i, j), Information(0.003, 0.003), PoseGraphEdge::kLoop));
        ++added;
      }
      PoseGraphOptions opt;
      opt.outlier_rejection = Rejection(mode);
      const DriftRun d = RunDrift(s, loops, opt);
      int correct_lost = 0, wrong_kept = 0;
      for (size_t k = 0; k < loops.size(); ++k) {
        const bool active = d.result.edges[s.odometry_edges.size() + k].active;
        if (k < 10 && !active) ++correct_lost;
        if (k >= 10 && active) ++wrong_kept;
      }
      std::printf(
          "[%s] two laps seed %d: ATE odometry %.4f m, optimised %.4f m (ratio %.3f), correct lost %d, "
          "wrong kept %d, %d solves\n",
          mode.c_str(), int(seed), d.ate_odometry, d.ate_optimised, d.ate_optimised / d.ate_odometry, correct_lost,
          wrong_kept, d.result.num_solves);
      EXPECT_LE(d.ate_optimised, 0.3 * d.ate_odometry) << mode << " seed " << seed << "\n" << d.result.brief_report;
      EXPECT_EQ(wrong_kept, 0) << mode << " seed " << seed;
      EXPECT_LE(correct_lost, 1) << mode << " seed " << seed;
      EXPECT_EQ(d.result.num_inactive_loop_edges, 4 + correct_lost);
    }
  }
}

// A loop edge whose measurement is off by 1 m and 30 degrees, with the same confidence as the true one.
PoseGraphEdge WrongLoop(const std::vector<Rigid3d>& gt) {
  const Rigid3d off = AxisAngle(30.0 * M_PI / 180, Eigen::Vector3d(0.3, 1, 0.2), Eigen::Vector3d(0.6, 0.0, 0.8));
  return MakeEdge(10, 30, off * Relative(gt, 10, 30), Information(0.002, 0.002), PoseGraphEdge::kLoop);
}

TEST(OptimPoseGraph, WrongLoopEdgeIsRejectedAndDoesNotHurt) {
  const int n = 40;
  const DriftScenario s = MakeDrift(n, 1, 11);
  const PoseGraphEdge loop =
      MakeEdge(n - 1, 0, Relative(s.gt, n - 1, 0), Information(0.002, 0.002), PoseGraphEdge::kLoop);
  const PoseGraphEdge wrong = WrongLoop(s.gt);
  for (const std::string mode : {"switchable", "prune"}) {
    PoseGraphOptions opt;
    opt.outlier_rejection = Rejection(mode);
    const DriftRun clean = RunDrift(s, {loop}, opt);
    const DriftRun dirty = RunDrift(s, {loop, wrong}, opt);
    const PoseGraphEdgeResult& we = dirty.result.edges.back();
    const PoseGraphEdgeResult& le = dirty.result.edges[dirty.result.edges.size() - 2];
    std::printf("[%s] ATE without wrong edge %.4f m, with %.4f m; wrong edge switch %.3g chi2 %.3g active %d\n",
                mode.c_str(), clean.ate_optimised, dirty.ate_optimised, we.switch_value, we.chi2, int(we.active));
    EXPECT_LE(dirty.ate_optimised, 1.1 * clean.ate_optimised) << mode << "\n" << dirty.result.brief_report;
    EXPECT_FALSE(we.active) << mode;
    EXPECT_TRUE(le.active) << mode;
    EXPECT_EQ(dirty.result.num_inactive_loop_edges, 1) << mode;
    if (mode == "switchable") {
      EXPECT_LT(we.switch_value, 0.5);
    }
  }
  // Without any outlier handling (plain least squares) the wrong edge does damage: the test has teeth.
  PoseGraphOptions none;
  none.outlier_rejection = LoopOutlierRejection::kNone;
  none.robust_loss = RobustLoss::kNone;
  const DriftRun clean = RunDrift(s, {loop}, none);
  const DriftRun dirty = RunDrift(s, {loop, wrong}, none);
  std::printf("[least squares] ATE without wrong edge %.4f m, with %.4f m\n", clean.ate_optimised, dirty.ate_optimised);
  EXPECT_GT(dirty.ate_optimised, 2.0 * clean.ate_optimised);
}

TEST(OptimPoseGraph, DisconnectedFramesAreMarkedAndLeftAtTheirInitialPose) {
  const int n = 20;
  std::vector<Rigid3d> gt = CircleTrajectory(n);
  std::vector<PoseGraphEdge> edges;
  const Matrix6d info = Information(0.01, 0.01);
  // Main component 0..13, a small island 14..17, and two isolated frames 18, 19.
  for (int k = 0; k + 1 < 14; ++k)
    edges.push_back(MakeEdge(k, k + 1, Relative(gt, k, k + 1), info, PoseGraphEdge::kOdometry));
  for (int k = 14; k + 1 < 18; ++k)
    edges.push_back(MakeEdge(k, k + 1, Relative(gt, k, k + 1), info, PoseGraphEdge::kOdometry));
  std::vector<Rigid3d> init = gt;
  for (int k = 1; k < n; ++k) init[k].translation += Eigen::Vector3d(0.05 * k, -0.02, 0.03);
  const PoseGraphResult r = OptimizePoseGraph(init, edges);
  ASSERT_EQ(r.in_main_component.size(), size_t(n));
  for (int k = 0; k < n; ++k) {
    EXPECT_EQ(r.in_main_component[k], k < 14) << k;
    if (k >= 14) {
      EXPECT_EQ(r.world_from_cam[k].translation, init[k].translation) << k;
      EXPECT_EQ(r.world_from_cam[k].rotation.coeffs(), init[k].rotation.coeffs()) << k;
    } else {
      EXPECT_LT((r.world_from_cam[k].translation - gt[k].translation).norm(), 1e-6) << k;
    }
  }
  EXPECT_EQ(r.num_disconnected_frames, 6);
  for (size_t e = 13; e < edges.size(); ++e) EXPECT_FALSE(r.edges[e].active) << e;

  // The largest component need not contain frame 0: then its smallest frame is the gauge.
  std::vector<PoseGraphEdge> edges2;
  edges2.push_back(MakeEdge(0, 1, Relative(gt, 0, 1), info, PoseGraphEdge::kOdometry));
  for (int k = 5; k + 1 < n; ++k)
    edges2.push_back(MakeEdge(k, k + 1, Relative(gt, k, k + 1), info, PoseGraphEdge::kOdometry));
  const PoseGraphResult r2 = OptimizePoseGraph(init, edges2);
  EXPECT_FALSE(r2.in_main_component[0]);
  EXPECT_TRUE(r2.in_main_component[5]);
  EXPECT_EQ(r2.world_from_cam[5].translation, init[5].translation);
  for (int k = 6; k < n; ++k)  // consistent with frame 5's (shifted) pose: relative poses restored
    EXPECT_LT((Relative(r2.world_from_cam, 5, k).translation - Relative(gt, 5, k).translation).norm(), 1e-6) << k;
  EXPECT_EQ(r2.num_disconnected_frames, 5);
}

TEST(OptimPoseGraph, ResultDoesNotDependOnThreadCount) {
  const int n = 80;
  const DriftScenario s = MakeDrift(n, 2, 3);
  std::vector<PoseGraphEdge> extra;
  for (int k = 40; k < n; k += 5)
    extra.push_back(MakeEdge(k - 40, k, Relative(s.gt, k - 40, k), Information(0.003, 0.003), PoseGraphEdge::kLoop));
  extra.push_back(WrongLoop(s.gt));
  for (const std::string mode : {"switchable", "prune"}) {
    PoseGraphOptions o1, o2;
    o1.outlier_rejection = o2.outlier_rejection = Rejection(mode);
    o1.num_threads = 1;
    o2.num_threads = 2;
    const DriftRun a = RunDrift(s, extra, o1);
    const DriftRun b = RunDrift(s, extra, o2);
    ASSERT_EQ(a.result.world_from_cam.size(), b.result.world_from_cam.size());
    for (size_t k = 0; k < a.result.world_from_cam.size(); ++k) {
      EXPECT_EQ(0, std::memcmp(a.result.world_from_cam[k].translation.data(),
                               b.result.world_from_cam[k].translation.data(), 3 * sizeof(double)))
          << mode << " frame " << k;
      EXPECT_EQ(0, std::memcmp(a.result.world_from_cam[k].rotation.coeffs().data(),
                               b.result.world_from_cam[k].rotation.coeffs().data(), 4 * sizeof(double)))
          << mode << " frame " << k;
    }
    EXPECT_EQ(a.result.iterations, b.result.iterations) << mode;
    // Ceres' own threads (allowed explicitly) give a result as good, though not bit-stable.
    PoseGraphOptions o3 = o2;
    o3.allow_thread_nondeterminism = true;
    const DriftRun t2 = RunDrift(s, extra, o3);
    EXPECT_NEAR(t2.ate_optimised, a.ate_optimised, 1e-6) << mode;
    // Same inputs twice: same outputs.
    const DriftRun c = RunDrift(s, extra, o1);
    for (size_t k = 0; k < a.result.world_from_cam.size(); ++k)
      EXPECT_EQ(0, std::memcmp(a.result.world_from_cam[k].translation.data(),
                               c.result.world_from_cam[k].translation.data(), 3 * sizeof(double)));
  }
}

TEST(OptimPoseGraph, MalformedEdgesAndOptionsThrow) {
  const std::vector<Rigid3d> poses(3);
  auto edge = [](frame_id_t i, frame_id_t j) {
    return MakeEdge(i, j, Rigid3d(), Matrix6d::Identity(), PoseGraphEdge::kOdometry);
  };
  EXPECT_THROW(OptimizePoseGraph(poses, {edge(0, 3)}), InputError);
  EXPECT_THROW(OptimizePoseGraph(poses, {edge(1, 1)}), InputError);
  PoseGraphEdge bad = edge(0, 1);
  bad.information(0, 1) = 0.5;  // not symmetric
  EXPECT_THROW(OptimizePoseGraph(poses, {bad}), InputError);
  bad = edge(0, 1);
  bad.information(3, 3) = -1.0;  // indefinite
  try {
    OptimizePoseGraph(poses, {edge(1, 2), bad});
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "pose_graph.edges[1]");
  }
  bad = edge(0, 1);
  bad.j_from_i.translation.x() = std::nan("");
  EXPECT_THROW(OptimizePoseGraph(poses, {bad}), InputError);
  // A singular (PSD) information is accepted: a direction without information stays free.
  PoseGraphEdge singular = edge(0, 1);
  singular.information(2, 2) = 0.0;
  EXPECT_NO_THROW(OptimizePoseGraph(poses, {singular, edge(1, 2)}));

  PoseGraphOptions o;
  try {
    ReadOptions(YAML::Load("{robust_loss: tukey}"), "pose_graph", "test.yaml", &o);
    ADD_FAILURE() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "pose_graph.robust_loss");
    EXPECT_NE(std::string(e.what()).find("tukey"), std::string::npos);
  }
  o = PoseGraphOptions{};
  o.linear_solver = ceres::SPARSE_SCHUR;  // a Schur solver has no landmarks to eliminate here
  EXPECT_THROW(o.Check(), ConfigError);
  o = PoseGraphOptions{};
  o.num_threads = 0;
  EXPECT_THROW(o.Check(), ConfigError);
  o = PoseGraphOptions{};
  o.switch_inactive_below = 1.0;
  EXPECT_THROW(o.Check(), ConfigError);
  EXPECT_NO_THROW(PoseGraphOptions{}.Check());
}

TEST(OptimPoseGraph, EdgeChi2MatchesTheDocumentedResidual) {
  // Pose j displaced by 0.1 m along its own x and rotated 0.02 rad about its own z relative to the
  // measurement: delta = j_from_i * (world_from_i)^-1 * world_from_j = that displacement, so
  // r = (0.1, 0, 0, 0, 0, 0.02) and with information diag(1,2,3,4,5,6):
  // chi2 = 1 * 0.01 + 6 * 0.0004 = 0.0124.
  const Rigid3d wi = AxisAngle(0.3, Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(1, 2, 3));
  const Rigid3d j_from_i = AxisAngle(0.2, Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0.5, 0, 0));
  const Rigid3d wj_exact = wi * j_from_i.Inverse();
  const Rigid3d d = AxisAngle(0.02, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0.1, 0, 0));
  PoseGraphEdge e = MakeEdge(0, 1, j_from_i, Matrix6d::Zero(), PoseGraphEdge::kOdometry);
  e.information.diagonal() << 1, 2, 3, 4, 5, 6;
  EXPECT_NEAR(PoseGraphEdgeChi2(e, wi, wj_exact), 0.0, 1e-20);
  // 2 * sin(0.01) = 0.0199997 rather than 0.02: the small-angle residual is 2 q.vec().
  const double rz = 2 * std::sin(0.01);
  EXPECT_NEAR(PoseGraphEdgeChi2(e, wi, wj_exact * d), 0.01 + 6 * rz * rz, 1e-14);
}

}  // namespace
}  // namespace recon
