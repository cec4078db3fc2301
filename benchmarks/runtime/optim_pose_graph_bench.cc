// Runtime of the global optimisation (pipeline/optim): pose graph of 1000 frames with 50 loop
// closures (target <= 1 s) and RGB-D bundle adjustment over 200 frames (target <= 10 s on 2 cores).
//
//   build-*/bench/optim_pose_graph_bench --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
//   build/bench/optim_pose_graph_bench --benchmark_filter=Walk   (the session-length scan below)
//
// Synthetic inputs, generated once per process with fixed seeds:
//  - pose graph: 5 laps of 200 frames around a 4 m circle with a height wave; odometry edges with
//    Gaussian noise (4 mm, 0.17 deg) plus a 0.03 deg/frame yaw bias and a 0.5 % scale error; 50 loop edges from lap L
//    to lap L-1 at the same angle (exact), plus (variant "with_outliers") 5 wrong loops (0.5-1 m, 17-40 deg).
//  - bundle adjustment: 200 frames along a gently turning path, ~9000 landmarks, each visible in a
//    run of 3-10 consecutive frames (uniform), ~300 observations per frame; pixel noise 0.5 px,
//    depth noise 1.425e-3 z^2; matches between consecutive frames of each track; initial poses
//    perturbed by 2 cm / 0.6 deg.
// Args: threads (1 = the deterministic default; 2 = allow_thread_nondeterminism with 2 Ceres
// threads), and for BA the linear solver. The result check (ATE / pose error) runs once
// before timing and is printed, as is the 1-vs-2-thread byte comparison of the pose graph.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <sys/resource.h>

#include "pipeline/core/rigid_fit.h"
#include "pipeline/optim/bundle_adjustment.h"
#include "pipeline/optim/pose_graph.h"

namespace recon {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

Rigid3d RotVec(const Eigen::Vector3d& w, const Eigen::Vector3d& t) {
  const double a = w.norm();
  return a > 0 ? Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a)), t)
               : Rigid3d(Eigen::Quaterniond::Identity(), t);
}

Matrix6d Info(double st, double sr) {
  Matrix6d m = Matrix6d::Zero();
  m.diagonal() << Eigen::Vector3d::Constant(1 / (st * st)), Eigen::Vector3d::Constant(1 / (sr * sr));
  return m;
}

struct GraphFixture {
  std::vector<Rigid3d> gt, init;
  std::vector<PoseGraphEdge> edges;      // odometry + 50 loops
  std::vector<PoseGraphEdge> edges_out;  // + 5 wrong loops
};

const GraphFixture& Graph() {
  static const GraphFixture g = [] {
    GraphFixture f;
    const int laps = 5, per_lap = 200, n = laps * per_lap;
    for (int k = 0; k < n; ++k) {
      const double a = 2 * M_PI * k / per_lap;
      const Eigen::Vector3d c(4 * std::cos(a), 0.3 * std::sin(3 * a) + 0.05 * k / per_lap, 4 * std::sin(a));
      f.gt.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(-a - M_PI / 2, Eigen::Vector3d::UnitY())), c);
    }
    std::mt19937_64 rng(1);
    std::normal_distribution<double> nt(0, 0.004), nr(0, 0.003);
    f.init.push_back(f.gt[0]);
    for (int k = 0; k + 1 < n; ++k) {
      Rigid3d z = f.gt[k + 1].Inverse() * f.gt[k];
      z.translation *= 1.005;
      z = RotVec(Eigen::Vector3d(0.0001, 0.0005, 0), Eigen::Vector3d::Zero()) * z;
      const Eigen::Vector3d w(nr(rng), nr(rng), nr(rng)), t(nt(rng), nt(rng), nt(rng));
      z = RotVec(w, t) * z;
      PoseGraphEdge e;
      e.i = k;
      e.j = k + 1;
      e.j_from_i = z;
      e.information = Info(0.004, 0.003);
      f.edges.push_back(e);
      f.init.push_back(f.init.back() * z.Inverse());
    }
    // 50 loops: lap L frame k sees lap L-1 frame k, k = 0, 16, 32, ... (13 per lap pair, 50 in all).
    for (int c = 0; c < 50; ++c) {
      const int lap = 1 + c % (laps - 1);
      const int k = (c / (laps - 1)) * 16 + 3;
      PoseGraphEdge e;
      e.i = (lap - 1) * per_lap + k;
      e.j = lap * per_lap + k;
      e.j_from_i = f.gt[e.j].Inverse() * f.gt[e.i];
      e.information = Info(0.003, 0.003);
      e.kind = PoseGraphEdge::kLoop;
      f.edges.push_back(e);
    }
    f.edges_out = f.edges;
    std::uniform_int_distribution<int> fr(0, n - 1);
    for (int added = 0; added < 5;) {
      const int i = fr(rng), j = fr(rng);
      if (std::abs(i - j) < 10) continue;
      PoseGraphEdge e;
      e.i = i;
      e.j = j;
      e.j_from_i = RotVec(Eigen::Vector3d(0.3 + 0.1 * added, 0.1, 0), Eigen::Vector3d(0.5, 0.2 * added, 0.3)) *
                   (f.gt[j].Inverse() * f.gt[i]);
      e.information = Info(0.003, 0.003);
      e.kind = PoseGraphEdge::kLoop;
      f.edges_out.push_back(e);
      ++added;
    }
    return f;
  }();
  return g;
}

double Ate(const std::vector<Rigid3d>& est, const std::vector<Rigid3d>& gt) {
  std::vector<Eigen::Vector3d> a, b;
  for (size_t k = 0; k < est.size(); ++k) {
    a.push_back(est[k].translation);
    b.push_back(gt[k].translation);
  }
  return std::sqrt(FitRigid(a, b).mse);
}

bool SameBits(const std::vector<Rigid3d>& a, const std::vector<Rigid3d>& b) {
  for (size_t k = 0; k < a.size(); ++k)
    if (std::memcmp(a[k].translation.data(), b[k].translation.data(), 24) ||
        std::memcmp(a[k].rotation.coeffs().data(), b[k].rotation.coeffs().data(), 32))
      return false;
  return true;
}

// range(0): threads; range(1): 0 switchable, 1 prune; range(2): 0 clean, 1 with 5 wrong loops.
void BM_PoseGraph1000Frames50Loops(benchmark::State& state) {
  const GraphFixture& g = Graph();
  PoseGraphOptions o;
  o.num_threads = static_cast<int>(state.range(0));
  o.allow_thread_nondeterminism = o.num_threads > 1;
  o.outlier_rejection = state.range(1) == 0 ? LoopOutlierRejection::kSwitchable : LoopOutlierRejection::kPrune;
  const std::vector<PoseGraphEdge>& edges = state.range(2) == 0 ? g.edges : g.edges_out;
  const PoseGraphResult check = OptimizePoseGraph(g.init, edges, o);
  PoseGraphOptions o1 = o;
  o1.num_threads = 1;
  const bool same = SameBits(check.world_from_cam, OptimizePoseGraph(g.init, edges, o1).world_from_cam);
  std::fprintf(stderr,
               "pose graph %s threads %d %s: ATE odometry %.4f m -> %.4f m, inactive loops %d, %d solves, "
               "%d iterations, bit-equal to 1 thread: %s\n",
               LoopOutlierRejectionChoices().NameOf(o.outlier_rejection).c_str(), o.num_threads,
               state.range(2) ? "with 5 wrong loops" : "clean", Ate(g.init, g.gt), Ate(check.world_from_cam, g.gt),
               check.num_inactive_loop_edges, check.num_solves, check.iterations, same ? "yes" : "NO");
  std::fprintf(stderr, "%s", check.brief_report.c_str());
  for (auto _ : state) {
    PoseGraphResult r = OptimizePoseGraph(g.init, edges, o);
    benchmark::DoNotOptimize(r.world_from_cam.data());
  }
  state.counters["frames"] = static_cast<double>(g.init.size());
  state.counters["edges"] = static_cast<double>(edges.size());
}
BENCHMARK(BM_PoseGraph1000Frames50Loops)
    ->ArgsProduct({{1, 2}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

struct BaFixture {
  Intrinsics K;
  std::vector<Rigid3d> gt, init;
  std::vector<BaFrameObservations> frames;
  std::vector<BaMatchList> matches;
  size_t num_observations = 0, num_landmarks = 0;
};

const BaFixture& Ba() {
  static const BaFixture b = [] {
    BaFixture f;
    const int n = 200;
    for (int k = 0; k < n; ++k) {
      const double yaw = 0.004 * k + 0.05 * std::sin(0.05 * k);
      f.gt.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()) *
                                           Eigen::AngleAxisd(0.03 * std::sin(0.1 * k), Eigen::Vector3d::UnitX())),
                        Eigen::Vector3d(0.03 * k, 0.05 * std::sin(0.07 * k), 0.01 * k));
    }
    std::mt19937_64 rng(2);
    std::uniform_real_distribution<double> uu(20, 620), uv(20, 460), ud(1.0, 4.0);
    std::uniform_int_distribution<int> ul(3, 10), ub(0, n - 3);
    std::normal_distribution<double> npx(0, 0.5), nz(0, 1);
    f.frames.resize(n);
    std::map<std::pair<int, int>, BaMatchList> pair_matches;
    const int target_landmarks = 9000;
    for (int l = 0; l < target_landmarks; ++l) {
      const int len = ul(rng);
      const int first = std::min(ub(rng), n - len);
      const int mid = first + len / 2;
      const Eigen::Vector3d X = f.gt[mid] * f.K.Backproject(uu(rng), uv(rng), ud(rng));
      int prev_frame = -1;
      uint32_t prev_kp = 0;
      int seen = 0;
      for (int k = first; k < first + len; ++k) {
        const Eigen::Vector3d pc = f.gt[k].Inverse() * X;
        if (pc.z() < 0.3) continue;
        const Eigen::Vector2d uvp = f.K.Project(pc) + Eigen::Vector2d(npx(rng), npx(rng));
        if (!f.K.InImage(uvp.x(), uvp.y())) continue;
        const uint32_t kp = static_cast<uint32_t>(f.frames[k].keypoints_px.size());
        f.frames[k].keypoints_px.push_back(uvp);
        f.frames[k].depth_m.push_back(pc.z() + 1.425e-3 * pc.z() * pc.z() * nz(rng));
        if (prev_frame >= 0) {
          BaMatchList& ml = pair_matches[{prev_frame, k}];
          ml.i = prev_frame;
          ml.j = k;
          ml.matches.emplace_back(prev_kp, kp);
        }
        prev_frame = k;
        prev_kp = kp;
        ++seen;
        ++f.num_observations;
      }
      if (seen >= 2) ++f.num_landmarks;
    }
    for (auto& [key, ml] : pair_matches) f.matches.push_back(std::move(ml));
    std::normal_distribution<double> n1(0, 1);
    f.init = f.gt;
    for (int k = 1; k < n; ++k)
      f.init[k] =
          RotVec(Eigen::Vector3d(n1(rng), n1(rng), n1(rng)) * 0.01, Eigen::Vector3d(n1(rng), n1(rng), n1(rng)) * 0.02) *
          f.gt[k];
    return f;
  }();
  return b;
}

double MeanPoseError(const std::vector<Rigid3d>& a, const std::vector<Rigid3d>& b) {
  double e = 0;
  for (size_t k = 0; k < a.size(); ++k) e += (a[k].translation - b[k].translation).norm();
  return e / a.size();
}

// range(0): threads (2 means allow_thread_nondeterminism with 2 Ceres threads);
// range(1): 0 sparse_schur, 1 iterative_schur.
void BM_BundleAdjustment200Frames(benchmark::State& state) {
  const BaFixture& f = Ba();
  BundleAdjustmentOptions o;
  o.num_threads = static_cast<int>(state.range(0));
  o.allow_thread_nondeterminism = o.num_threads > 1;
  o.linear_solver = state.range(1) == 0 ? ceres::SPARSE_SCHUR : ceres::ITERATIVE_SCHUR;
  const BundleAdjustmentResult check = RunBundleAdjustment(f.K, f.init, f.frames, f.matches, o);
  std::fprintf(stderr,
               "BA %s threads %d: %d landmarks, %d observations (%.0f per frame), pose error %.4f -> %.5f m, "
               "reprojection RMSE %.2f -> %.3f px, %d iterations, %s\n",
               LinearSolverName(o.linear_solver).c_str(), o.num_threads, check.num_landmarks, check.num_observations,
               double(check.num_observations) / f.frames.size(), MeanPoseError(f.init, f.gt),
               MeanPoseError(check.world_from_cam, f.gt), check.reprojection_rmse_before_px,
               check.reprojection_rmse_after_px, check.iterations, check.converged ? "converged" : "NOT converged");
  for (auto _ : state) {
    BundleAdjustmentResult r = RunBundleAdjustment(f.K, f.init, f.frames, f.matches, o);
    benchmark::DoNotOptimize(r.world_from_cam.data());
  }
  state.counters["observations"] = static_cast<double>(check.num_observations);
  state.counters["landmarks"] = static_cast<double>(check.num_landmarks);
}
BENCHMARK(BM_BundleAdjustment200Frames)
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// Cost against session length (issue 23): a walk of N frames back and forth along a line in passes
// of 300 frames (the synthetic "walk" trajectory's shape), odometry with noise and a yaw/scale bias,
// every frame after the first pass closing loops to the frames at the same place in the last three
// passes (about 3 loops per frame, as refine_bundle accepts on walk_1000/5000); default options.
// Printed: CPU time per frame, solves, iterations. Arg: frames.
struct Walk {
  std::vector<Rigid3d> gt, init;
  std::vector<PoseGraphEdge> edges;
};

Walk MakeWalk(int n) {
  constexpr int kPass = 300;
  Walk w;
  for (int k = 0; k < n; ++k) {
    const int pass = k / kPass, s = k % kPass;
    const double x = (pass % 2 == 0 ? s : kPass - 1 - s) * 0.01;  // 3 m along the wall, then back
    const double yaw = 0.3 * std::sin(0.02 * k);
    w.gt.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY())),
                      Eigen::Vector3d(x, 0.05 * std::sin(0.05 * k), 0.02 * std::cos(0.03 * k)));
  }
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nt(0, 0.002), nr(0, 0.002);
  w.init.push_back(w.gt[0]);
  for (int k = 0; k + 1 < n; ++k) {
    Rigid3d z = w.gt[k + 1].Inverse() * w.gt[k];
    z.translation *= 1.003;
    z = RotVec(Eigen::Vector3d(0.00005, 0.0002, 0), Eigen::Vector3d::Zero()) * z;
    z = RotVec(Eigen::Vector3d(nr(rng), nr(rng), nr(rng)), Eigen::Vector3d(nt(rng), nt(rng), nt(rng))) * z;
    PoseGraphEdge e;
    e.i = k;
    e.j = k + 1;
    e.j_from_i = z;
    e.information = Info(0.002, 0.002);
    w.edges.push_back(e);
    w.init.push_back(w.init.back() * z.Inverse());
  }
  std::normal_distribution<double> lt(0, 0.001), lr(0, 0.001);
  for (int k = kPass; k < n; ++k) {
    const int pass = k / kPass, s = k % kPass;
    for (int back = 1; back <= 3 && back <= pass; ++back) {
      const int p = pass - back;
      const int same = p % 2 == pass % 2 ? s : kPass - 1 - s;  // the frame of pass p at this place
      PoseGraphEdge e;
      e.i = p * kPass + same;
      e.j = k;
      e.j_from_i = RotVec(Eigen::Vector3d(lr(rng), lr(rng), lr(rng)), Eigen::Vector3d(lt(rng), lt(rng), lt(rng))) *
                   (w.gt[e.j].Inverse() * w.gt[e.i]);
      e.information = Info(0.001, 0.001);
      e.kind = PoseGraphEdge::kLoop;
      w.edges.push_back(e);
    }
  }
  return w;
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_utime.tv_usec * 1e-6 + u.ru_stime.tv_sec + u.ru_stime.tv_usec * 1e-6;
}

void BM_PoseGraphWalk(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Walk w = MakeWalk(n);
  const PoseGraphOptions o;
  for (auto _ : state) {
    const double c0 = CpuSeconds();
    const PoseGraphResult r = OptimizePoseGraph(w.init, w.edges, o);
    const double cpu = CpuSeconds() - c0;
    std::fprintf(stderr,
                 "walk %d frames, %zu edges: CPU %.2f s (%.3f ms/frame), %d solves, %d iterations, ATE %.4f -> "
                 "%.4f m, inactive loops %d\n%s",
                 n, w.edges.size(), cpu, 1000 * cpu / n, r.num_solves, r.iterations, Ate(w.init, w.gt),
                 Ate(r.world_from_cam, w.gt), r.num_inactive_loop_edges, r.brief_report.c_str());
    // Ceres' time split of each solve (linear solver against residual and Jacobian evaluation).
    std::istringstream report(r.full_report);
    for (std::string line; std::getline(report, line);)
      if (line.find("Linear solver  ") != std::string::npos ||
          line.find("Jacobian & residual evaluation") != std::string::npos || line.find("Total  ") != std::string::npos)
        std::fprintf(stderr, "  %s\n", line.c_str());
    state.counters["cpu_ms_per_frame"] = 1000 * cpu / n;
    state.counters["iterations"] = r.iterations;
  }
}
BENCHMARK(BM_PoseGraphWalk)->Arg(1000)->Arg(5000)->Iterations(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace recon

BENCHMARK_MAIN();
