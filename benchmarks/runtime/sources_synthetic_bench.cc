// Synthetic RGB-D rendering speed (sources/synthetic.h), one thread, 640x480.
//
// BM_Render/<preset>: SyntheticScene::Render of a trail frame (noise off), frames/s in "fps".
// BM_RenderNoisy: SyntheticSession::RenderFrame with the Kinect-like noise enabled (middle).
// BM_SceneBuild/<preset>: scene construction (textures) with one OpenMP thread.
// BM_PeerRemap: the yardstick on the same machine in the same run: cv::remap of a 640x480 BGR
// image with bilinear interpolation (a comparable per-pixel texture fetch), one OpenCV thread.
// Report Render fps (real time and per CPU-second of the thread) and the ratio
// BM_Render time / BM_PeerRemap time (less sensitive to machine load).
#include <benchmark/benchmark.h>
#include <omp.h>

#include <time.h>

#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/sources/synthetic.h"

namespace {

const char* kPresets[] = {"near", "middle", "far"};

// CPU seconds of the calling thread: on a shared, loaded machine frames per CPU-second is the
// figure comparable across runs ("fps" counts real time).
double ThreadCpuS() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

recon::SyntheticOptions Opts(const char* preset) {
  recon::SyntheticOptions o;
  o.preset = preset;
  o.trajectory = "trail";
  o.num_frames = 60;
  o.seed = 1;
  return o;
}

const recon::SyntheticSession& Session(const char* preset) {
  static std::map<std::string, std::unique_ptr<recon::SyntheticSession>> cache;
  auto& s = cache[preset];
  if (!s) s = std::make_unique<recon::SyntheticSession>(Opts(preset));
  return *s;
}

void BM_Render(benchmark::State& state) {
  const char* preset = kPresets[state.range(0)];
  const recon::SyntheticSession& s = Session(preset);
  state.SetLabel(preset);
  cv::Mat color, depth;
  int i = 0;
  const double cpu0 = ThreadCpuS();
  for (auto _ : state) {
    s.scene().Render(s.trajectory()[size_t(i)], s.options().intrinsics, &color, &depth);
    benchmark::DoNotOptimize(color.data);
    i = (i + 1) % s.num_frames();
  }
  state.counters["fps"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["fps_cpu"] = double(state.iterations()) / (ThreadCpuS() - cpu0);
}
BENCHMARK(BM_Render)->DenseRange(0, 2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderNoisy(benchmark::State& state) {
  recon::SyntheticOptions o = Opts("middle");
  o.noise.enabled = true;
  static const recon::SyntheticSession s(o);
  cv::Mat color, depth;
  int i = 0;
  const double cpu0 = ThreadCpuS();
  for (auto _ : state) {
    s.RenderFrame(i, &color, &depth);
    benchmark::DoNotOptimize(color.data);
    i = (i + 1) % s.num_frames();
  }
  state.counters["fps"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["fps_cpu"] = double(state.iterations()) / (ThreadCpuS() - cpu0);
}
BENCHMARK(BM_RenderNoisy)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SceneBuild(benchmark::State& state) {
  const char* preset = kPresets[state.range(0)];
  state.SetLabel(preset);
  const recon::SyntheticSceneOptions so = recon::MakeSceneOptions(Opts(preset));
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  size_t bytes = 0;
  for (auto _ : state) {
    recon::SyntheticScene scene(so);
    bytes = scene.texture_bytes();
    benchmark::DoNotOptimize(bytes);
  }
  omp_set_num_threads(threads);
  state.counters["texture_MB"] = double(bytes) / 1e6;
}
BENCHMARK(BM_SceneBuild)->DenseRange(0, 2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void BM_PeerRemap(benchmark::State& state) {
  cv::setNumThreads(1);
  cv::Mat src(1024, 1024, CV_8UC3), dst;
  cv::randu(src, 0, 255);
  cv::Mat map_x(480, 640, CV_32FC1), map_y(480, 640, CV_32FC1);
  for (int r = 0; r < 480; ++r)
    for (int c = 0; c < 640; ++c) {
      // A perspective-like warp so the fetches are not a plain copy.
      map_x.at<float>(r, c) = float(100 + c * 1.3 + 0.0004 * r * c);
      map_y.at<float>(r, c) = float(80 + r * 1.2 + 0.0003 * c * c);
    }
  const double cpu0 = ThreadCpuS();
  for (auto _ : state) {
    cv::remap(src, dst, map_x, map_y, cv::INTER_LINEAR);
    benchmark::DoNotOptimize(dst.data);
  }
  state.counters["fps"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["fps_cpu"] = double(state.iterations()) / (ThreadCpuS() - cpu0);
}
BENCHMARK(BM_PeerRemap)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
