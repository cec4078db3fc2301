// Decoding cost of one extracted frame, one thread: the colour PNG (zlib level 1, as
// extract_frames writes it) through cv::imdecode and through png_fast_read.h, the depth EXR (ZIP)
// through the pipeline's reader, SHA-256 of a feature-file-sized buffer (what every artifact
// write pays), the encoding of a match picture (cv::imencode vs png_fast_write.h), the depth EXR's
// encoding (OpenEXR's writer with its zlib vs exr_fast_write.h) and the decoding of one raw TUM
// frame (colour and depth PNG as extract_frames reads them: its input floor). The frame is the first of
// ../shared/data/tum_fr1_rpy_450_649 (a synthetic 640x480 image when the data is absent; the PNG numbers then mean
// less). Compare the PNG pair as a ratio:
//   io_decode_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfOutputFile.h>
#include <ImfThreading.h>
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "pipeline/io/exr_depth.h"
#include "pipeline/io/exr_fast_write.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/png_fast_read.h"
#include "pipeline/io/png_fast_write.h"
#include "pipeline/sources/frame_source.h"

namespace {

namespace fs = std::filesystem;

std::string FirstOf(const fs::path& dir) {
  std::vector<std::string> files;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files.empty() ? std::string() : files.front();
}

const fs::path kSession = fs::path(RECON_SHARED_DATA) / "tum_fr1_rpy_450_649";

const std::vector<uchar>& ColourPng() {
  static const std::vector<uchar> png = [] {
    const std::string f = FirstOf(kSession / "rgb");
    cv::Mat img = f.empty() ? cv::Mat() : cv::imread(f, cv::IMREAD_COLOR);
    if (img.empty()) {
      img.create(480, 640, CV_8UC3);
      cv::randu(img, 0, 255);
      cv::blur(img, img, cv::Size(5, 5));
    }
    std::vector<uchar> out;
    cv::imencode(".png", img, out, {cv::IMWRITE_PNG_COMPRESSION, 1});
    return out;
  }();
  return png;
}

void BM_PngOpenCv(benchmark::State& state) {
  const std::vector<uchar>& png = ColourPng();
  for (auto _ : state) benchmark::DoNotOptimize(cv::imdecode(png, cv::IMREAD_COLOR).data);
}
BENCHMARK(BM_PngOpenCv)->Unit(benchmark::kMillisecond);

void BM_PngFast(benchmark::State& state) {
  const std::vector<uchar>& png = ColourPng();
  for (auto _ : state) benchmark::DoNotOptimize(recon::DecodePngFast(png.data(), png.size()).image.data);
}
BENCHMARK(BM_PngFast)->Unit(benchmark::kMillisecond);

// A match picture's kind of image (two frames side by side, lines drawn over them), written as
// the correspondence stage writes pictures: cv::imencode at zlib level 1 vs png_fast_write.h.
const cv::Mat& PictureImage() {
  static const cv::Mat pic = [] {
    const cv::Mat frame = cv::imdecode(ColourPng(), cv::IMREAD_COLOR);
    cv::Mat out;
    cv::hconcat(frame, frame, out);
    cv::RNG rng(1);
    for (int i = 0; i < 600; ++i)
      cv::line(out, cv::Point(rng.uniform(0, 640), rng.uniform(0, 480)),
               cv::Point(rng.uniform(640, 1280), rng.uniform(0, 480)), cv::Scalar(0, 255, 0), 1, cv::LINE_AA);
    return out;
  }();
  return pic;
}

void BM_PngWriteOpenCv(benchmark::State& state) {
  std::vector<uchar> png;
  for (auto _ : state) {
    cv::imencode(".png", PictureImage(), png, {cv::IMWRITE_PNG_COMPRESSION, 1});
    benchmark::DoNotOptimize(png.data());
  }
  state.counters["bytes"] = static_cast<double>(png.size());
}
BENCHMARK(BM_PngWriteOpenCv)->Unit(benchmark::kMillisecond);

void BM_PngWriteFast(benchmark::State& state) {
  std::vector<uint8_t> png;
  for (auto _ : state) {
    png = recon::EncodePngFast(PictureImage(), 1);
    benchmark::DoNotOptimize(png.data());
  }
  state.counters["bytes"] = static_cast<double>(png.size());
}
BENCHMARK(BM_PngWriteFast)->Unit(benchmark::kMillisecond);

void BM_DepthExr(benchmark::State& state) {
  static const std::string path = [] {
    const std::string p =
        (fs::temp_directory_path() / ("io_decode_bench_" + std::to_string(::getpid()) + ".exr")).string();
    const std::string f = FirstOf(kSession / "depth");
    cv::Mat d = f.empty() ? cv::Mat(480, 640, CV_32FC1, cv::Scalar(1.5f)) : recon::LoadDepthMetres(f, 5000.0);
    recon::WriteDepthExr(p, d);
    return p;
  }();
  for (auto _ : state) benchmark::DoNotOptimize(recon::ReadDepthExr(path).data);
}
BENCHMARK(BM_DepthExr)->Unit(benchmark::kMillisecond);

const cv::Mat& FirstDepth() {
  static const cv::Mat d = [] {
    const std::string f = FirstOf(kSession / "depth");
    return f.empty() ? cv::Mat(480, 640, CV_32FC1, cv::Scalar(1.5f)) : recon::LoadDepthMetres(f, 5000.0);
  }();
  return d;
}

class MemoryOStream : public Imf::OStream {
 public:
  MemoryOStream() : Imf::OStream("memory") {}
  void write(const char c[], int n) override {
    if (pos_ + n > bytes.size()) bytes.resize(pos_ + n);
    std::memcpy(bytes.data() + pos_, c, n);
    pos_ += n;
  }
  uint64_t tellp() override { return pos_; }
  void seekp(uint64_t pos) override { pos_ = pos; }
  std::vector<char> bytes;

 private:
  uint64_t pos_ = 0;
};

// OpenEXR's own writer (ZIP, its zlib, no thread pool): what WriteDepthExr used before exr_fast_write.h.
void BM_DepthExrWriteOpenExr(benchmark::State& state) {
  Imf::setGlobalThreadCount(0);
  cv::Mat d = FirstDepth().clone();
  size_t bytes = 0;
  for (auto _ : state) {
    MemoryOStream os;
    Imf::Header header(d.cols, d.rows);
    header.compression() = Imf::ZIP_COMPRESSION;
    header.channels().insert("Y", Imf::Channel(Imf::FLOAT));
    Imf::OutputFile file(os, header);
    Imf::FrameBuffer fb;
    fb.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(d.ptr<float>()), 4, 4 * d.cols));
    file.setFrameBuffer(fb);
    file.writePixels(d.rows);
    bytes = os.bytes.size();
  }
  state.counters["bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_DepthExrWriteOpenExr)->Unit(benchmark::kMillisecond);

// exr_fast_write.h at libdeflate level N (WriteDepthExr uses 1).
void BM_DepthExrWriteFast(benchmark::State& state) {
  const cv::Mat& d = FirstDepth();
  size_t bytes = 0;
  for (auto _ : state) bytes = recon::EncodeExrFloatChannel(d, "Y", {}, static_cast<int>(state.range(0))).size();
  state.counters["bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_DepthExrWriteFast)->Arg(1)->Arg(4)->Arg(6)->Unit(benchmark::kMillisecond);

// One raw frame of the session as extract_frames reads it (colour PNG to BGR, 16-bit depth PNG to metres).
void BM_TumFrameDecode(benchmark::State& state) {
  const std::string c = FirstOf(kSession / "rgb"), d = FirstOf(kSession / "depth");
  if (c.empty() || d.empty()) {
    state.SkipWithError("SKIPPED: ../shared/data/tum_fr1_rpy_450_649 not found");
    return;
  }
  for (auto _ : state) {
    benchmark::DoNotOptimize(recon::LoadColor(c).data);
    benchmark::DoNotOptimize(recon::LoadDepthMetres(d, 5000.0).data);
  }
}
BENCHMARK(BM_TumFrameDecode)->Unit(benchmark::kMillisecond);

void BM_Sha256(benchmark::State& state) {
  const std::vector<uint8_t> bytes(static_cast<size_t>(state.range(0)), 0x5a);
  for (auto _ : state) benchmark::DoNotOptimize(recon::Sha256Hex(bytes.data(), bytes.size()));
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * state.range(0));
}
BENCHMARK(BM_Sha256)->Arg(400 << 10)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
