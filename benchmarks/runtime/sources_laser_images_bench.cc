// Runtime of the laser frame images on the 3DTK scans (../shared/data/3dtk_slam6d_example_scans,
// 226 scan lines x 360 points), one thread: the organised range image of a read scan, the
// bearing-angle image (Zhuang et al. eqs. 2-3, diagonal neighbour, float + 8-bit), and our SURF
// (DetectorOptions defaults, threads = 1) on that 8-bit image. One iteration = one scan, cycling
// through the three. The paper's figures (Core2 Duo 1.83 GHz): BA image <= 55 ms, SURF 70-120 ms.
//   sources_laser_images_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <vector>

#include "pipeline/features/detector.h"
#include "pipeline/sources/range_image.h"

namespace {

namespace fs = std::filesystem;

const std::vector<recon::RangeImage>& Images() {
  static const std::vector<recon::RangeImage> images = [] {
    std::vector<recon::RangeImage> out;
    const fs::path dir = fs::path(RECON_SHARED_DATA) / "3dtk_slam6d_example_scans";
    for (int i = 0; i < 3; ++i) {
      const fs::path f = dir / ("scan00" + std::to_string(i) + ".3d");
      if (!fs::exists(f)) return std::vector<recon::RangeImage>{};
      out.push_back(recon::BuildRangeImage(recon::ReadLaserScan(f.string()), recon::LaserImageOptions{}));
    }
    return out;
  }();
  return images;
}

bool Ready(benchmark::State& state) {
  cv::setNumThreads(1);
  if (!Images().empty()) return true;
  state.SkipWithError("SKIPPED: ../shared/data/3dtk_slam6d_example_scans not found");
  return false;
}

void BM_BearingAngleImage(benchmark::State& state) {
  if (!Ready(state)) return;
  size_t i = 0;
  for (auto _ : state) {
    const recon::RangeImage& im = Images()[i];
    const cv::Mat ba = recon::BearingAngleImage(im.points, im.valid, recon::BearingNeighbour::kDiagonal);
    const cv::Mat u8 = recon::BearingAngleToU8(ba);
    benchmark::DoNotOptimize(u8.data);
    i = (i + 1) % Images().size();
  }
}

void BM_OrganisedRangeImageFromScan(benchmark::State& state) {
  if (!Ready(state)) return;
  const recon::LaserScan scan =
      recon::ReadLaserScan((fs::path(RECON_SHARED_DATA) / "3dtk_slam6d_example_scans" / "scan000.3d").string());
  for (auto _ : state) {
    const recon::RangeImage im = recon::BuildRangeImage(scan, recon::LaserImageOptions{});
    benchmark::DoNotOptimize(im.range_m.data);
  }
}

void BM_SurfOnBearingAngleImage(benchmark::State& state) {
  if (!Ready(state)) return;
  std::vector<cv::Mat> u8;
  for (const auto& im : Images()) u8.push_back(recon::BearingAngleToU8(recon::BearingAngleImage(im.points, im.valid)));
  recon::DetectorOptions o;
  o.surf.threads = 1;
  size_t i = 0, keypoints = 0, count = 0;
  for (auto _ : state) {
    const recon::FeatureSet f = recon::DetectFeatures(u8[i], o);
    benchmark::DoNotOptimize(f.descriptors.data);
    keypoints += f.size();
    ++count;
    i = (i + 1) % u8.size();
  }
  state.counters["keypoints/scan"] = count ? static_cast<double>(keypoints) / count : 0.0;
}

BENCHMARK(BM_BearingAngleImage)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_OrganisedRangeImageFromScan)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_SurfOnBearingAngleImage)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
