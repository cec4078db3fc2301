// Runtime of the pairwise alignment steps (issue 5 target: correspondence filtering + alignment
// <= 5 ms median per pair; the feature-based fit should be well under 1 ms).
//   FitRigid / Eigen::umeyama      one closed-form fit on 300 correspondences (peer: Eigen)
//   FitRigidIterative              the seed-000 loop on 300 correspondences, 5 mm noise, 15 % outliers
//   CloudFromDepth                 640x480 depth -> stride-4 cloud with normals
//   IcpPointToPlane                two 640x480 depth images, stride 4, from a perturbed init
//   IcpGeneralized                 the same with GICP (for comparison)
// Single thread (none of these use OpenMP). Run: build/bench/registration_fit_bench
//   --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <random>

#include "pipeline/core/rigid_fit.h"
#include "pipeline/registration/icp.h"
#include "pipeline/registration/iterative_fit.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct Correspondences {
  std::vector<Eigen::Vector3d> src, tgt;
};

Correspondences Make300() {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> xy(-1.5, 1.5), z(0.8, 4.0), u(-1, 1);
  std::normal_distribution<double> noise(0, 0.005);
  const Rigid3d T(Eigen::Quaterniond(Eigen::AngleAxisd(4 * kDeg, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                  Eigen::Vector3d(0.05, -0.02, 0.1));
  Correspondences c;
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d p(xy(rng), xy(rng), z(rng));
    c.src.push_back(p);
    Eigen::Vector3d q = T * p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    if (i % 7 == 0) q += 0.5 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    c.tgt.push_back(q);
  }
  return c;
}

void BM_FitRigid300(benchmark::State& state) {
  const Correspondences c = Make300();
  for (auto _ : state) benchmark::DoNotOptimize(FitRigid(c.src, c.tgt));
}
BENCHMARK(BM_FitRigid300)->Unit(benchmark::kMicrosecond);

void BM_EigenUmeyama300(benchmark::State& state) {
  const Correspondences c = Make300();
  Eigen::Matrix3Xd s(3, c.src.size()), t(3, c.tgt.size());
  for (size_t i = 0; i < c.src.size(); ++i) {
    s.col(i) = c.src[i];
    t.col(i) = c.tgt[i];
  }
  for (auto _ : state) benchmark::DoNotOptimize(Eigen::umeyama(s, t, false));
}
BENCHMARK(BM_EigenUmeyama300)->Unit(benchmark::kMicrosecond);

void BM_FitRigidIterative300(benchmark::State& state) {
  const Correspondences c = Make300();
  IterativeFitOptions o;
  o.max_mse_m2 = 1e-4;
  int iterations = 0;
  for (auto _ : state) {
    const IterativeFitResult r = FitRigidIterative(c.src, c.tgt, o);
    iterations = r.iterations;
    benchmark::DoNotOptimize(r);
  }
  state.counters["fits"] = iterations;
}
BENCHMARK(BM_FitRigidIterative300)->Unit(benchmark::kMicrosecond);

// A convex room (floor, ceiling, tilted walls, ramp, panel) ray-cast analytically.
cv::Mat RenderRoom(const Rigid3d& world_from_cam, const Intrinsics& K) {
  struct Plane {
    Eigen::Vector3d n;
    double c;
  };
  const std::vector<Plane> planes = {{Eigen::Vector3d(0, 1, 0), 1.2},
                                     {Eigen::Vector3d(0, -1, 0), 1.4},
                                     {Eigen::Vector3d(-1, 0, 0.2).normalized(), 2.0},
                                     {Eigen::Vector3d(1, 0.1, 0.25).normalized(), 1.8},
                                     {Eigen::Vector3d(0.15, 0.1, 1).normalized(), 3.5},
                                     {Eigen::Vector3d(0, 0.7, 0.7).normalized(), 2.2},
                                     {Eigen::Vector3d(-0.5, -0.3, 0.8).normalized(), 2.4}};
  cv::Mat depth(K.height, K.width, CV_32FC1, cv::Scalar(0));
  const Eigen::Matrix3d R = world_from_cam.R();
  const Eigen::Vector3d o = world_from_cam.translation;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, 1.0);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d d = R * Eigen::Vector3d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
      double best = INFINITY;
      for (const Plane& p : planes) {
        const double nd = p.n.dot(d);
        if (nd > 1e-12) best = std::min(best, (p.c - p.n.dot(o)) / nd);
      }
      // Kinect-like noise: sigma = 1.425e-3 * z^2 m (Khoshelham and Elberink 2012).
      if (std::isfinite(best)) depth.at<float>(v, u) = float(best + 1.425e-3 * best * best * noise(rng));
    }
  return depth;
}

struct IcpScene {
  Intrinsics K;  // 640x480, 525 px
  cv::Mat source, target;
  Rigid3d init;
  IcpScene() {
    const Rigid3d world_from_target(
        Eigen::Quaterniond(Eigen::AngleAxisd(2 * kDeg, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
        Eigen::Vector3d(0.03, -0.01, 0.04));
    source = RenderRoom(Rigid3d(), K);
    target = RenderRoom(world_from_target, K);
    init = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * kDeg, Eigen::Vector3d(1, 0, 0))),
                   Eigen::Vector3d(0.01, 0, 0)) *
           world_from_target.Inverse();
  }
};

void BM_CloudFromDepthStride4(benchmark::State& state) {
  const IcpScene s;
  DepthCloudOptions o;
  o.pixel_stride = 4;
  size_t n = 0;
  for (auto _ : state) {
    const RegistrationCloud c = CloudFromDepth(s.target, s.K, o);
    n = c.size();
    benchmark::DoNotOptimize(c);
  }
  state.counters["points"] = double(n);
}
BENCHMARK(BM_CloudFromDepthStride4)->Unit(benchmark::kMillisecond);

void BM_IcpPointToPlane640x480Stride4(benchmark::State& state) {
  const IcpScene s;
  IcpOptions o;
  o.method = IcpMethod::kPointToPlane;
  o.cloud.pixel_stride = 4;
  IcpResult r;
  for (auto _ : state) {
    r = RefineIcpDepth(s.source, s.K, s.target, s.K, s.init, o);
    benchmark::DoNotOptimize(r);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["src_points"] = r.num_source_points;
  state.counters["fitness"] = r.fitness;
}
BENCHMARK(BM_IcpPointToPlane640x480Stride4)->Unit(benchmark::kMillisecond);

// For comparison (not a target): GICP (PCL's FLANN k-d tree, 20-neighbour covariances).
void BM_IcpGeneralized640x480Stride4(benchmark::State& state) {
  const IcpScene s;
  IcpOptions o;
  o.method = IcpMethod::kGeneralized;
  o.cloud.pixel_stride = 4;
  IcpResult r;
  for (auto _ : state) {
    r = RefineIcpDepth(s.source, s.K, s.target, s.K, s.init, o);
    benchmark::DoNotOptimize(r);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["fitness"] = r.fitness;
}
BENCHMARK(BM_IcpGeneralized640x480Stride4)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace recon

BENCHMARK_MAIN();
