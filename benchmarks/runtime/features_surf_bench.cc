// Runtime of our SURF against OpenCV 4.6 SIFT, ORB and AKAZE on 20 real 640x480 frames of
// ../shared/data/tum_fr1_rpy_450_649 (every 9th frame), one thread (cv::setNumThreads(1), SURF
// threads = 1), the same keypoint cap for all (DetectorOptions defaults, 1500).
// One iteration = detection + description of one frame (cycling through the 20); counters report
// keypoints per frame. BM_SurfOverSiftRatio alternates SURF and SIFT on each frame and reports the
// ratio of their thread CPU times (robust to a shared machine's load). Compare ratios, e.g.
//   features_surf_bench --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "pipeline/features/detector_options.h"

namespace {

namespace fs = std::filesystem;

const std::vector<cv::Mat>& Frames() {
  static const std::vector<cv::Mat> frames = [] {
    std::vector<cv::Mat> out;
    const fs::path dir = fs::path(RECON_SHARED_DATA) / "tum_fr1_rpy_450_649" / "rgb";
    if (!fs::is_directory(dir)) return out;
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".png") files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    for (size_t i = 0; i < files.size() && out.size() < 20; i += 9)
      out.push_back(cv::imread(files[i], cv::IMREAD_COLOR));
    return out;
  }();
  return frames;
}

void Run(benchmark::State& state, const recon::DetectorOptions& opts) {
  cv::setNumThreads(1);
  const std::vector<cv::Mat>& frames = Frames();
  if (frames.empty()) {
    state.SkipWithError("SKIPPED: ../shared/data not found");
    return;
  }
  size_t i = 0, keypoints = 0, count = 0;
  for (auto _ : state) {
    const recon::FeatureSet f = recon::DetectFeatures(frames[i], opts);
    benchmark::DoNotOptimize(f.descriptors.data);
    keypoints += f.size();
    ++count;
    i = (i + 1) % frames.size();
  }
  state.counters["keypoints/frame"] = count ? static_cast<double>(keypoints) / count : 0.0;
}

recon::DetectorOptions Opts(const std::string& type, bool upright = false) {
  recon::DetectorOptions o;
  if (!recon::DetectorTypeNamed(type, &o.type)) throw std::invalid_argument("unknown detector type " + type);
  o.surf.upright = upright;
  o.surf.threads = 1;
  return o;
}

void BM_Surf(benchmark::State& s) { Run(s, Opts("surf")); }
void BM_SurfMsurf(benchmark::State& s) {
  recon::DetectorOptions o = Opts("surf");
  o.surf.msurf = true;
  Run(s, o);
}
void BM_SurfUpright(benchmark::State& s) { Run(s, Opts("surf", true)); }
void BM_SurfPaper(benchmark::State& s) {
  recon::DetectorOptions o = Opts("surf");
  o.surf = recon::SurfOptions::Paper();
  Run(s, o);
}
void BM_Sift(benchmark::State& s) { Run(s, Opts("sift")); }
void BM_Orb(benchmark::State& s) { Run(s, Opts("orb")); }
void BM_Akaze(benchmark::State& s) { Run(s, Opts("akaze")); }

// SURF and SIFT alternately on the same frame, each timed with the thread's CPU clock, so both see
// the same machine load; counter surf_over_sift = sum SURF time / sum SIFT time.
double ThreadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
void BM_SurfOverSiftRatio(benchmark::State& state) {
  cv::setNumThreads(1);
  const std::vector<cv::Mat>& frames = Frames();
  if (frames.empty()) {
    state.SkipWithError("SKIPPED: ../shared/data not found");
    return;
  }
  const recon::DetectorOptions surf = Opts("surf"), sift = Opts("sift");
  double t_surf = 0, t_sift = 0;
  size_t i = 0;
  for (auto _ : state) {
    const double t0 = ThreadCpuMs();
    const recon::FeatureSet a = recon::DetectFeatures(frames[i], surf);
    const double t1 = ThreadCpuMs();
    const recon::FeatureSet b = recon::DetectFeatures(frames[i], sift);
    const double t2 = ThreadCpuMs();
    benchmark::DoNotOptimize(a.descriptors.data);
    benchmark::DoNotOptimize(b.descriptors.data);
    t_surf += t1 - t0;
    t_sift += t2 - t1;
    i = (i + 1) % frames.size();
  }
  state.counters["surf_ms"] = t_surf / state.iterations();
  state.counters["sift_ms"] = t_sift / state.iterations();
  state.counters["surf_over_sift"] = t_sift > 0 ? t_surf / t_sift : 0.0;
}

BENCHMARK(BM_SurfOverSiftRatio)->Unit(benchmark::kMillisecond)->Iterations(60);
BENCHMARK(BM_Surf)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_SurfMsurf)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_SurfUpright)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_SurfPaper)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Sift)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Orb)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Akaze)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
