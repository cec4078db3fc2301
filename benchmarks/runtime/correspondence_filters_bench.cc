// Runtime of the correspondence stage for one frame pair, one thread:
//  - BM_FilterChain: the default chain (angle, lift, distance, area, curvature, RANSAC) on a
//    synthetic pair of ~1000 matches (points 0.5-3 m, Kinect depth noise, 30% wrong matches);
//    counters <step>_us are the chain's own per-step wall times (mean per iteration; use the
//    median aggregate). Target: total <= 2 ms median, no step above half of the total.
//  - BM_ChainStep/<k>: step k of the default chain alone on the set it sees in the chain (CPU
//    time is robust against a loaded machine, unlike the wall-time counters).
//  - BM_PaperChain: FilterChainOptions::Paper() (seed 000 exactly: nearest-triangle area filter,
//    no RANSAC) on the same pair, with the same per-step counters.
//  - BM_Neighbours/<0 brute force, 1 k-d tree>: the nearest-triangle neighbour search of the area
//    filter (9 neighbours of each kept point) on the set the paper chain's area step sees.
//  - BM_MinimalFit/<0 FitRigid (SVD), 1 FitMinimalSample (closed form)>: one 4-point fit.
//  - BM_LiftKeypoints / BM_KeypointCurvatures: the per-frame work shared by all pairs of a frame.
//  - Matching, 1000 x 1000 64-float descriptors (700 true matches): ours brute force and k-d tree,
//    with the peers OpenCV BFMatcher and FlannBasedMatcher measured in the same run (ratio 0.8 and
//    mutual check for all; the peers' mutual check is a second, reverse search).
// Run: build/bench/correspondence_filters_bench --benchmark_repetitions=5
//      --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <random>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "pipeline/correspondence/curvature.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/correspondence/filter_chain.h"
#include "pipeline/correspondence/knn.h"
#include "pipeline/correspondence/matching.h"
#include "pipeline/correspondence/seeding.h"
#include "tests/support/synthetic_pair.h"

namespace recon {
namespace {

struct Fixture {
  SyntheticPair pair;
  FrameKeypoints source, target;
  FilterChainOptions opts;
  Fixture() : pair(MakeSyntheticPair(SyntheticPairOptions{}, 1)) {
    source.pixels = pair.pixels_s;
    target.pixels = pair.pixels_t;
    source.image_width = target.image_width = pair.intrinsics.width;
    source.points = LiftKeypoints(pair.depth_s, pair.intrinsics, source.pixels);
    target.points = LiftKeypoints(pair.depth_t, pair.intrinsics, target.pixels);
    source.curvatures = ComputeKeypointCurvatures(pair.depth_s, pair.intrinsics, source.pixels, opts.curvature);
    target.curvatures = ComputeKeypointCurvatures(pair.depth_t, pair.intrinsics, target.pixels, opts.curvature);
  }
};

const Fixture& F() {
  static const Fixture f;
  return f;
}

void RunChain(benchmark::State& state, const FilterChainOptions& opts) {
  const Fixture& f = F();
  std::vector<double> step_us(opts.steps.size(), 0.0);
  double total_us = 0;
  size_t kept = 0;
  for (auto _ : state) {
    const FilterChainResult r = ApplyFilterChain(opts, f.pair.matches, f.source, f.target, 12345);
    for (size_t k = 0; k < r.steps.size(); ++k) step_us[k] += r.steps[k].time_us;
    total_us += r.total_time_us;
    kept = r.kept.size();
    benchmark::DoNotOptimize(r.reasons.data());
  }
  for (size_t k = 0; k < step_us.size(); ++k)
    state.counters[opts.steps[k] + "_us"] = benchmark::Counter(step_us[k], benchmark::Counter::kAvgIterations);
  state.counters["total_us"] = benchmark::Counter(total_us, benchmark::Counter::kAvgIterations);
  state.counters["matches"] = static_cast<double>(f.pair.matches.size());
  state.counters["kept"] = static_cast<double>(kept);
}

void BM_FilterChain(benchmark::State& state) { RunChain(state, F().opts); }
BENCHMARK(BM_FilterChain)->Unit(benchmark::kMicrosecond);

void BM_PaperChain(benchmark::State& state) { RunChain(state, FilterChainOptions::Paper()); }
BENCHMARK(BM_PaperChain)->Unit(benchmark::kMicrosecond);

// One step of the default chain on exactly the set it sees inside the chain (the earlier steps
// applied once, outside the timing); the copy of the set is excluded with PauseTiming.
FilterStats RunStep(const std::string& name, const FilterChainOptions& o, const FrameKeypoints& src, uint64_t seed,
                    CorrespondenceSet* set) {
  const uint64_t s = StepSeed(seed, name);
  if (name == "angle") return AngleFilter(o.angle, src.image_width, set);
  if (name == "lift") return LiftFilter(o.lift, set);
  if (name == "distance") return DistanceFilter(o.distance, set);
  if (name == "rigid_distance") return RigidDistanceFilter(o.rigid_distance, s, set);
  if (name == "area") return AreaFilter(o.area, s, set);
  if (name == "curvature") return CurvatureFilter(o.curvature, set);
  return RansacFilter(o.ransac, s, set, nullptr);
}

void BM_ChainStep(benchmark::State& state) {
  const Fixture& f = F();
  const size_t k = static_cast<size_t>(state.range(0));
  const std::string& name = f.opts.steps[k];
  state.SetLabel(name);
  CorrespondenceSet before = GatherCorrespondences(f.pair.matches, f.source.pixels, f.target.pixels, f.source.points,
                                                   f.target.points, f.source.curvatures, f.target.curvatures);
  for (size_t j = 0; j < k; ++j) RunStep(f.opts.steps[j], f.opts, f.source, 12345, &before);
  CorrespondenceSet set;
  int input = 0;
  for (auto _ : state) {
    state.PauseTiming();
    set = before;
    state.ResumeTiming();
    input = RunStep(name, f.opts, f.source, 12345, &set).input;
  }
  state.counters["input"] = input;
}
BENCHMARK(BM_ChainStep)->DenseRange(0, 5)->Unit(benchmark::kMicrosecond);

void BM_Neighbours(benchmark::State& state) {
  const Fixture& f = F();
  const FilterChainOptions paper = FilterChainOptions::Paper();
  CorrespondenceSet set = GatherCorrespondences(f.pair.matches, f.source.pixels, f.target.pixels, f.source.points,
                                                f.target.points, f.source.curvatures, f.target.curvatures);
  for (const std::string& step : {"angle", "lift", "distance"}) RunStep(step, paper, f.source, 12345, &set);
  std::vector<Eigen::Vector3d> points;
  for (int i : set.KeptIndices()) points.push_back(set.point_s[i]);
  const int k = (paper.area.triangles_per_point + 2) / 3 + 1;
  std::vector<int> nn;
  for (auto _ : state) {
    if (state.range(0) == 0)
      NearestNeighboursBruteForce(points, k, &nn);
    else
      NearestNeighbours(points, k, &nn);
    benchmark::DoNotOptimize(nn.data());
  }
  state.SetLabel(state.range(0) == 0 ? "brute_force" : "kd_tree");
  state.counters["points"] = static_cast<double>(points.size());
}
BENCHMARK(BM_Neighbours)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_MinimalFit(benchmark::State& state) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  const Rigid3d T(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix(),
                  Eigen::Vector3d(0.1, 0, 0.05));
  std::vector<Eigen::Vector3d> s(4), t(4);
  for (int a = 0; a < 4; ++a) {
    s[a] = Eigen::Vector3d(u(rng), u(rng), 2 + u(rng));
    t[a] = T * s[a] + 0.003 * Eigen::Vector3d(u(rng), u(rng), u(rng));
  }
  const int idx[4] = {0, 1, 2, 3};
  for (auto _ : state) {
    Rigid3d out;
    if (state.range(0) == 0)
      out = FitRigid(s, t).target_from_source;
    else
      FitMinimalSample(s, t, idx, 4, &out);
    benchmark::DoNotOptimize(out.translation.data());
  }
  state.SetLabel(state.range(0) == 0 ? "svd" : "closed_form");
}
BENCHMARK(BM_MinimalFit)->Arg(0)->Arg(1)->Unit(benchmark::kNanosecond);

void BM_LiftKeypoints(benchmark::State& state) {
  const Fixture& f = F();
  for (auto _ : state) {
    auto p = LiftKeypoints(f.pair.depth_s, f.pair.intrinsics, f.source.pixels);
    benchmark::DoNotOptimize(p.data());
  }
  state.counters["keypoints"] = static_cast<double>(f.source.pixels.size());
}
BENCHMARK(BM_LiftKeypoints)->Unit(benchmark::kMicrosecond);

void BM_KeypointCurvatures(benchmark::State& state) {
  const Fixture& f = F();
  for (auto _ : state) {
    auto c = ComputeKeypointCurvatures(f.pair.depth_s, f.pair.intrinsics, f.source.pixels, f.opts.curvature);
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["keypoints"] = static_cast<double>(f.source.pixels.size());
}
BENCHMARK(BM_KeypointCurvatures)->Unit(benchmark::kMicrosecond);

// ---- Matching ----

struct Descriptors {
  cv::Mat ds, dt;
  std::vector<int8_t> lap_s, lap_t;
  Descriptors() {
    std::mt19937_64 rng(5);
    std::normal_distribution<float> g(0.f, 1.f);
    const int n = 1000;
    dt = cv::Mat(n, 64, CV_32F);
    ds = cv::Mat(n, 64, CV_32F);
    lap_s.resize(n);
    lap_t.resize(n);
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < 64; ++c) dt.at<float>(r, c) = g(rng);
      cv::normalize(dt.row(r), dt.row(r));
      lap_t[r] = (rng() & 1) ? 1 : -1;
    }
    for (int s = 0; s < n; ++s) {
      const int t = (s * 7) % n;
      for (int c = 0; c < 64; ++c) ds.at<float>(s, c) = s < 700 ? dt.at<float>(t, c) + 0.05f * g(rng) : g(rng);
      cv::normalize(ds.row(s), ds.row(s));
      lap_s[s] = s < 700 ? lap_t[t] : ((rng() & 1) ? 1 : -1);
    }
  }
};

const Descriptors& D() {
  static const Descriptors d;
  return d;
}

void BM_MatchOursBrute(benchmark::State& state) {
  const Descriptors& d = D();
  MatchOptions o;
  const bool gate = state.range(0) != 0;
  size_t n = 0;
  for (auto _ : state) {
    auto m =
        MatchDescriptors(d.ds, d.dt, gate ? d.lap_s : std::vector<int8_t>{}, gate ? d.lap_t : std::vector<int8_t>{}, o);
    n = m.size();
    benchmark::DoNotOptimize(m.data());
  }
  state.counters["matches"] = static_cast<double>(n);
}
BENCHMARK(BM_MatchOursBrute)->Arg(0)->Arg(1)->ArgName("laplacian")->Unit(benchmark::kMicrosecond);

void BM_MatchOursKdTree(benchmark::State& state) {
  const Descriptors& d = D();
  MatchOptions o;
  o.method = MatchMethod::kKdTree;
  const bool gate = state.range(0) != 0;
  size_t n = 0;
  for (auto _ : state) {
    auto m =
        MatchDescriptors(d.ds, d.dt, gate ? d.lap_s : std::vector<int8_t>{}, gate ? d.lap_t : std::vector<int8_t>{}, o);
    n = m.size();
    benchmark::DoNotOptimize(m.data());
  }
  state.counters["matches"] = static_cast<double>(n);
}
BENCHMARK(BM_MatchOursKdTree)->Arg(0)->Arg(1)->ArgName("laplacian")->Unit(benchmark::kMicrosecond);

// Peer: ratio test by knnMatch(k=2) forward, mutual check by match() backward.
template <typename Matcher> size_t PeerMatch(Matcher& fwd, Matcher& bwd, const Descriptors& d) {
  std::vector<std::vector<cv::DMatch>> knn;
  fwd.knnMatch(d.ds, d.dt, knn, 2);
  std::vector<cv::DMatch> back;
  bwd.match(d.dt, d.ds, back);
  size_t n = 0;
  for (const auto& k : knn)
    if (k.size() == 2 && k[0].distance < 0.8f * k[1].distance && back[k[0].trainIdx].trainIdx == k[0].queryIdx) ++n;
  return n;
}

void BM_MatchPeerOpenCvBF(benchmark::State& state) {
  const Descriptors& d = D();
  cv::BFMatcher fwd(cv::NORM_L2), bwd(cv::NORM_L2);
  size_t n = 0;
  for (auto _ : state) n = PeerMatch(fwd, bwd, d);
  state.counters["matches"] = static_cast<double>(n);
}
BENCHMARK(BM_MatchPeerOpenCvBF)->Unit(benchmark::kMicrosecond);

void BM_MatchPeerOpenCvFlann(benchmark::State& state) {
  const Descriptors& d = D();
  // Same index parameters as ours: 4 randomised trees, 64 checks.
  cv::FlannBasedMatcher fwd(cv::makePtr<cv::flann::KDTreeIndexParams>(4), cv::makePtr<cv::flann::SearchParams>(64));
  cv::FlannBasedMatcher bwd(cv::makePtr<cv::flann::KDTreeIndexParams>(4), cv::makePtr<cv::flann::SearchParams>(64));
  size_t n = 0;
  for (auto _ : state) {
    fwd.clear();
    bwd.clear();
    n = PeerMatch(fwd, bwd, d);  // index built inside, as in ours
  }
  state.counters["matches"] = static_cast<double>(n);
}
BENCHMARK(BM_MatchPeerOpenCvFlann)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace recon

int main(int argc, char** argv) {
  // One thread everywhere: OpenMP (and Eigen through it) and OpenCV.
#ifdef _OPENMP
  omp_set_num_threads(1);
#endif
  Eigen::setNbThreads(1);
  cv::setNumThreads(1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
