// Runtime of map fusion on synthetic 640x480 frames (sources/synthetic.h, "middle" room, Kinect-like
// noise) at 1 cm voxels, 1 and 2 OpenMP threads:
//   BM_VoxelFusion/threads      frames/s of VoxelMap::Integrate (target >= 30 on 2 cores)
//   BM_TsdfIntegrate/threads    frames/s of TsdfVolume::Integrate
//   BM_TsdfMesh/threads         marching cubes after 30 frames
//   BM_OpenCvHashTsdf/threads   peer: OpenCV 4.6 rgbd HashTSDF volume, same frames, same voxel size
//                               and truncation (only when built with RECON_BENCH_OPENCV_RGBD and
//                               linked with opencv_rgbd)
//   BM_VoxelMemory/frames, BM_TsdfMemory/frames: one long loop in one room; counters give the map's
//                               own accounting and the process peak RSS (getrusage).
// Run: build/bench/fusion_bench --benchmark_filter='Fusion|Tsdf' --benchmark_repetitions=3
#include <benchmark/benchmark.h>
#include <omp.h>
#include <sys/resource.h>

#include <memory>
#include <vector>

#include "pipeline/fusion/tsdf.h"
#include "pipeline/fusion/voxel_map.h"
#include "pipeline/sources/synthetic.h"

#if defined(RECON_BENCH_OPENCV_RGBD)
#include <opencv2/core/utility.hpp>
#include <opencv2/rgbd/volume.hpp>
#endif

namespace recon {
namespace {

constexpr int kFrames = 30;

struct Frames {
  SyntheticOptions options;
  std::vector<cv::Mat> color, depth;
  std::vector<Rigid3d> poses;
};

const Frames& GetFrames() {
  static const Frames frames = [] {
    Frames f;
    f.options.preset = "middle";
    f.options.trajectory = "trail";
    f.options.num_frames = kFrames;
    f.options.noise.enabled = true;
    SyntheticSession session(f.options);
    f.color.resize(kFrames);
    f.depth.resize(kFrames);
    f.poses = session.trajectory();
#pragma omp parallel for schedule(dynamic, 1)
    for (int i = 0; i < kFrames; ++i) session.RenderFrame(i, &f.color[i], &f.depth[i]);
    return f;
  }();
  return frames;
}

double PeakRssMiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // ru_maxrss is in KiB on Linux
}

void BM_VoxelFusion(benchmark::State& state) {
  const Frames& f = GetFrames();
  omp_set_num_threads(static_cast<int>(state.range(0)));
  VoxelMap map;
  for (int i = 0; i < kFrames; ++i) map.Integrate(f.color[i], f.depth[i], f.options.intrinsics, f.poses[i]);
  int i = 0;
  for (auto _ : state) {
    map.Integrate(f.color[i], f.depth[i], f.options.intrinsics, f.poses[i]);
    i = (i + 1) % kFrames;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["voxels"] = static_cast<double>(map.NumVoxels());
  state.counters["map_MiB"] = map.MemoryBytes() / 1048576.0;
}
BENCHMARK(BM_VoxelFusion)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TsdfIntegrate(benchmark::State& state) {
  const Frames& f = GetFrames();
  omp_set_num_threads(static_cast<int>(state.range(0)));
  TsdfVolume vol;
  for (int i = 0; i < kFrames; ++i) vol.Integrate(f.color[i], f.depth[i], f.options.intrinsics, f.poses[i]);
  int i = 0;
  for (auto _ : state) {
    vol.Integrate(f.color[i], f.depth[i], f.options.intrinsics, f.poses[i]);
    i = (i + 1) % kFrames;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["blocks"] = static_cast<double>(vol.NumBlocks());
  state.counters["map_MiB"] = vol.MemoryBytes() / 1048576.0;
}
BENCHMARK(BM_TsdfIntegrate)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TsdfMesh(benchmark::State& state) {
  const Frames& f = GetFrames();
  omp_set_num_threads(static_cast<int>(state.range(0)));
  TsdfVolume vol;
  for (int i = 0; i < kFrames; ++i) vol.Integrate(f.color[i], f.depth[i], f.options.intrinsics, f.poses[i]);
  size_t triangles = 0;
  for (auto _ : state) triangles = vol.ExtractMesh().triangles.size();
  state.counters["triangles"] = static_cast<double>(triangles);
}
BENCHMARK(BM_TsdfMesh)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_VoxelExtract(benchmark::State& state) {
  const Frames& f = GetFrames();
  omp_set_num_threads(static_cast<int>(state.range(0)));
  VoxelFusionOptions opt;
  opt.outlier_removal.enabled = state.range(1) != 0;
  VoxelMap map(opt);
  for (int i = 0; i < kFrames; ++i) map.Integrate(f.color[i], f.depth[i], f.options.intrinsics, f.poses[i]);
  size_t points = 0;
  for (auto _ : state) points = map.ExtractPoints().size();
  state.counters["points"] = static_cast<double>(points);
}
BENCHMARK(BM_VoxelExtract)->Args({1, 0})->Args({2, 0})->Args({2, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

#if defined(RECON_BENCH_OPENCV_RGBD)
void BM_OpenCvHashTsdf(benchmark::State& state) {
  const Frames& f = GetFrames();
  const int threads = static_cast<int>(state.range(0));
  cv::setNumThreads(threads);
  omp_set_num_threads(threads);
  const TsdfOptions ours;
  cv::Ptr<cv::kinfu::VolumeParams> p = cv::kinfu::VolumeParams::defaultParams(cv::kinfu::VolumeType::HASHTSDF);
  // makeVolume(const VolumeParams&) is not exported by Debian's libopencv_rgbd; the long form is.
  cv::Ptr<cv::kinfu::Volume> vol =
      cv::kinfu::makeVolume(cv::kinfu::VolumeType::HASHTSDF, static_cast<float>(ours.voxel_size_m), p->pose.matrix,
                            p->raycastStepFactor, static_cast<float>(ours.truncation_m), p->maxWeight,
                            static_cast<float>(ours.depth_filter.max_depth_m), p->resolution);
  const Intrinsics& K = f.options.intrinsics;
  const cv::kinfu::Intr intr(static_cast<float>(K.fx), static_cast<float>(K.fy), static_cast<float>(K.cx),
                             static_cast<float>(K.cy));
  std::vector<cv::Matx44f> poses(kFrames);
  for (int i = 0; i < kFrames; ++i) {
    const Eigen::Matrix4d m = f.poses[i].ToMatrix();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) poses[i](r, c) = static_cast<float>(m(r, c));
  }
  for (int i = 0; i < kFrames; ++i) vol->integrate(f.depth[i], 1.0f, poses[i], intr, i);
  int i = 0, id = kFrames;
  for (auto _ : state) {
    vol->integrate(f.depth[i], 1.0f, poses[i], intr, id++);
    i = (i + 1) % kFrames;
  }
  state.SetItemsProcessed(state.iterations());
  cv::setNumThreads(-1);
}
BENCHMARK(BM_OpenCvHashTsdf)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
#endif

// One room, a loop of `frames` frames whose circumference is 3 m regardless of the frame count
// (so more frames revisit the same surfaces more densely, as a long recording of one room does).
template <typename Map> void RunMemory(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  omp_set_num_threads(2);
  SyntheticOptions o;
  o.preset = "middle";
  o.trajectory = "loop";
  o.num_frames = n;
  o.step_m = 3.0 / n;
  o.step_deg = 0.2;
  o.noise.enabled = true;
  const SyntheticSession session(o);
  for (auto _ : state) {
    Map map;
    constexpr int kChunk = 16;
    std::vector<cv::Mat> color(kChunk), depth(kChunk);
    double first_mib = 0;
    for (int start = 0; start < n; start += kChunk) {
      const int m = std::min(kChunk, n - start);
#pragma omp parallel for schedule(dynamic, 1)
      for (int k = 0; k < m; ++k) session.RenderFrame(start + k, &color[k], &depth[k]);
      for (int k = 0; k < m; ++k) map.Integrate(color[k], depth[k], o.intrinsics, session.trajectory()[start + k]);
      if (start == 0) first_mib = map.MemoryBytes() / 1048576.0;
    }
    state.counters["map_MiB_after_16"] = first_mib;
    state.counters["map_MiB"] = map.MemoryBytes() / 1048576.0;
    state.counters["peak_rss_MiB"] = PeakRssMiB();
  }
  state.counters["frames"] = n;
}
void BM_VoxelMemory(benchmark::State& state) { RunMemory<VoxelMap>(state); }
void BM_TsdfMemory(benchmark::State& state) { RunMemory<TsdfVolume>(state); }
BENCHMARK(BM_VoxelMemory)->Arg(2000)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_TsdfMemory)->Arg(2000)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace recon

BENCHMARK_MAIN();
