// The fast PNG path (pipeline/io/png_fast_read.h) against cv::imdecode, the reference it must
// equal bit for bit, and ReadColorImage's fallbacks and errors.
#include <gtest/gtest.h>
#include <libdeflate.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/io/color_image.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/png_fast_read.h"
#include "pipeline/io/png_fast_write.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// Smooth gradients, hard edges and noise, so every PNG filter type wins somewhere.
cv::Mat TestImage(int rows, int cols, int channels, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-12, 12);
  cv::Mat m(rows, cols, CV_8UC(channels));
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x)
      for (int c = 0; c < channels; ++c) {
        int v = (x * (c + 1) + y * (3 - c)) % 256;
        if ((x / 17 + y / 11) % 3 == 0) v = 255 - v;
        if (y > rows / 2) v += noise(rng);
        m.ptr<uint8_t>(y)[x * channels + c] = cv::saturate_cast<uint8_t>(v);
      }
  return m;
}

std::vector<uint8_t> Encode(const cv::Mat& img, std::vector<int> params = {}) {
  std::vector<uint8_t> png;
  EXPECT_TRUE(cv::imencode(".png", img, png, params));
  return png;
}

cv::Mat Reference(const std::vector<uint8_t>& png) { return cv::imdecode(png, cv::IMREAD_COLOR); }

bool SameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

void PutBe32(std::vector<uint8_t>* out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out->push_back(uint8_t(v >> s));
}

void PutChunk(std::vector<uint8_t>* out, const char* type, const uint8_t* body, size_t len) {
  PutBe32(out, uint32_t(len));
  const size_t at = out->size();
  out->insert(out->end(), type, type + 4);
  out->insert(out->end(), body, body + len);
  PutBe32(out, libdeflate_crc32(0, out->data() + at, len + 4));
}

// A PNG written by hand: 8-bit, colour type `colour` (0 grey, 2 RGB, 6 RGBA), every row filtered
// with filter (y % 5) (or `only_filter` when >= 0), the zlib stream split over IDAT chunks of
// `idat_bytes`. `pixels` is in PNG channel order (RGB / RGBA).
std::vector<uint8_t> HandMadePng(const cv::Mat& pixels, int colour, int only_filter, size_t idat_bytes) {
  const int bpp = pixels.channels(), w = pixels.cols, h = pixels.rows;
  const size_t row_bytes = size_t(w) * bpp;
  std::vector<uint8_t> filtered;
  std::vector<uint8_t> zero(row_bytes, 0);
  for (int y = 0; y < h; ++y) {
    const uint8_t* cur = pixels.ptr<uint8_t>(y);
    const uint8_t* up = y > 0 ? pixels.ptr<uint8_t>(y - 1) : zero.data();
    const int f = only_filter >= 0 ? only_filter : y % 5;
    filtered.push_back(uint8_t(f));
    for (size_t i = 0; i < row_bytes; ++i) {
      const int a = i >= size_t(bpp) ? cur[i - bpp] : 0, b = up[i], c = i >= size_t(bpp) ? up[i - bpp] : 0;
      int pred = 0;
      if (f == 1) pred = a;
      if (f == 2) pred = b;
      if (f == 3) pred = (a + b) >> 1;
      if (f == 4) pred = png_fast_read_detail::Paeth(a, b, c);
      filtered.push_back(uint8_t(cur[i] - pred));
    }
  }
  libdeflate_compressor* comp = libdeflate_alloc_compressor(6);
  std::vector<uint8_t> z(libdeflate_zlib_compress_bound(comp, filtered.size()));
  z.resize(libdeflate_zlib_compress(comp, filtered.data(), filtered.size(), z.data(), z.size()));
  libdeflate_free_compressor(comp);
  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> ihdr;
  PutBe32(&ihdr, uint32_t(w));
  PutBe32(&ihdr, uint32_t(h));
  ihdr.insert(ihdr.end(), {8, uint8_t(colour), 0, 0, 0});
  PutChunk(&out, "IHDR", ihdr.data(), ihdr.size());
  const char text[] = "Comment\0hand-made test image";
  PutChunk(&out, "tEXt", reinterpret_cast<const uint8_t*>(text), sizeof(text) - 1);  // ancillary: ignored
  for (size_t at = 0; at < z.size(); at += idat_bytes)
    PutChunk(&out, "IDAT", z.data() + at, std::min(idat_bytes, z.size() - at));
  PutChunk(&out, "IEND", nullptr, 0);
  return out;
}

PngFastReadResult Decode(const std::vector<uint8_t>& png) { return DecodePngFast(png.data(), png.size()); }

// Rewrites the CRC of the chunk starting at `chunk` (its length field) after an edit.
void FixCrc(std::vector<uint8_t>* png, size_t chunk) {
  const uint32_t len = png_fast_read_detail::Be32(png->data() + chunk);
  const uint32_t crc = libdeflate_crc32(0, png->data() + chunk + 4, len + 4);
  for (int k = 0; k < 4; ++k) (*png)[chunk + 8 + len + k] = uint8_t(crc >> (24 - 8 * k));
}

TEST(PngFastRead, EqualsOpenCvOnWhatOpenCvWrites) {
  int checked = 0;
  for (int channels : {1, 3, 4}) {
    for (const cv::Size size : {cv::Size(640, 480), cv::Size(97, 61), cv::Size(1, 1), cv::Size(3, 200)}) {
      const cv::Mat img = TestImage(size.height, size.width, channels, 7 + channels);
      for (int level : {0, 1, 3, 9}) {
        for (int strategy :
             {cv::IMWRITE_PNG_STRATEGY_DEFAULT, cv::IMWRITE_PNG_STRATEGY_FILTERED,
              cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv::IMWRITE_PNG_STRATEGY_RLE, cv::IMWRITE_PNG_STRATEGY_FIXED}) {
          const std::vector<uint8_t> png =
              Encode(img, {cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY, strategy});
          const PngFastReadResult r = Decode(png);
          ASSERT_EQ(r.status, PngFastReadResult::kOk) << r.message;
          ASSERT_TRUE(SameImage(r.image, Reference(png)))
              << channels << " channels " << size << " level " << level << " strategy " << strategy;
          ++checked;
        }
      }
    }
  }
  EXPECT_EQ(checked, 3 * 4 * 4 * 5);
}

TEST(PngFastRead, EveryFilterTypeAndSplitImageData) {
  for (int colour : {0, 2, 6}) {
    const int channels = colour == 0 ? 1 : colour == 2 ? 3 : 4;
    const cv::Mat pixels = TestImage(45, 77, channels, 100 + colour);
    for (int filter : {-1, 0, 1, 2, 3, 4}) {
      for (size_t idat : {size_t(1) << 20, size_t(100), size_t(1)}) {
        const std::vector<uint8_t> png = HandMadePng(pixels, colour, filter, idat);
        const PngFastReadResult r = Decode(png);
        ASSERT_EQ(r.status, PngFastReadResult::kOk) << r.message;
        const cv::Mat ref = Reference(png);
        ASSERT_FALSE(ref.empty());
        EXPECT_TRUE(SameImage(r.image, ref)) << "colour type " << colour << " filter " << filter << " idat " << idat;
        // ... and both are the pixels written (PNG order RGB(A) -> BGR).
        cv::Mat bgr;
        if (channels == 1) cv::cvtColor(pixels, bgr, cv::COLOR_GRAY2BGR);
        if (channels == 3) cv::cvtColor(pixels, bgr, cv::COLOR_RGB2BGR);
        if (channels == 4) cv::cvtColor(pixels, bgr, cv::COLOR_RGBA2BGR);
        EXPECT_TRUE(SameImage(r.image, bgr));
      }
    }
  }
}

// The fast writer's files decode to the exact pixels, through OpenCV and through the fast reader,
// for colour and grey, odd sizes, one row / column and every level (0 = stored); other types are refused.
TEST(PngFastWrite, DecodesToTheExactPixels) {
  for (const cv::Size size : {cv::Size(97, 61), cv::Size(1, 1), cv::Size(1, 40), cv::Size(33, 1)}) {
    for (const int channels : {1, 3}) {
      const cv::Mat img = TestImage(size.height, size.width, channels, 7);
      for (const int level : {0, 1, 6, 12}) {
        const std::vector<uint8_t> png = EncodePngFast(img, level);
        const cv::Mat back = cv::imdecode(png, cv::IMREAD_UNCHANGED);
        EXPECT_TRUE(SameImage(back, img)) << size << " channels " << channels << " level " << level;
        const PngFastReadResult fast = DecodePngFast(png.data(), png.size());
        ASSERT_EQ(fast.status, PngFastReadResult::kOk) << fast.message;
        cv::Mat want = img;
        if (channels == 1) cv::cvtColor(img, want, cv::COLOR_GRAY2BGR);
        EXPECT_TRUE(SameImage(fast.image, want)) << size << " channels " << channels << " level " << level;
      }
    }
  }
  EXPECT_THROW(EncodePngFast(cv::Mat()), std::invalid_argument);
  EXPECT_THROW(EncodePngFast(cv::Mat(4, 4, CV_16UC1, cv::Scalar(1))), std::invalid_argument);
  EXPECT_THROW(EncodePngFast(cv::Mat(4, 4, CV_8UC4, cv::Scalar(1))), std::invalid_argument);
  EXPECT_THROW(EncodePngFast(TestImage(4, 4, 3, 1), -1), std::invalid_argument);
  EXPECT_THROW(EncodePngFast(TestImage(4, 4, 3, 1), 13), std::invalid_argument);
  // Level 0 stores: the file is larger than the pixels (zlib framing, filter bytes).
  const cv::Mat big = TestImage(48, 64, 3, 3);
  EXPECT_GT(EncodePngFast(big, 0).size(), big.total() * 3);
}

TEST(PngFastRead, LeavesOtherKindsToOpenCv) {
  const cv::Mat img = TestImage(40, 50, 3, 1);
  cv::Mat img16;
  img.convertTo(img16, CV_16U, 257.0);
  cv::Mat grey;
  cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", img, jpeg));
  std::vector<uint8_t> interlaced = Encode(img);
  interlaced[8 + 8 + 12] = 1;  // IHDR interlace method (Adam7)
  FixCrc(&interlaced, 8);
  const std::vector<std::vector<uint8_t>> others = {Encode(img16), Encode(grey, {cv::IMWRITE_PNG_BILEVEL, 1}), jpeg,
                                                    interlaced};
  for (const auto& bytes : others) EXPECT_EQ(Decode(bytes).status, PngFastReadResult::kUnsupported);
  // ReadColorImage falls back to cv::imdecode for them.
  testing::TempDir d;
  for (size_t k = 0; k < 3; ++k) {
    const std::string path = d / ("other" + std::to_string(k) + (k == 2 ? ".jpg" : ".png"));
    WriteFileAtomic(path, others[k].data(), others[k].size());
    const cv::Mat got = ReadColorImage(path);
    EXPECT_TRUE(SameImage(got, cv::imread(path, cv::IMREAD_COLOR))) << path;
    EXPECT_EQ(got.type(), CV_8UC3);
  }
}

TEST(PngFastRead, CorruptFilesAreErrors) {
  const cv::Mat img = TestImage(30, 40, 3, 3);
  const std::vector<uint8_t> good = HandMadePng(img, 2, -1, 1 << 20);
  const size_t idat = 8 + 25 + 12 + 28;  // signature, IHDR, tEXt chunk: the IDAT chunk starts here
  ASSERT_EQ(std::string(reinterpret_cast<const char*>(good.data() + idat + 4), 4), "IDAT");
  auto status_message = [](const std::vector<uint8_t>& png) {
    const PngFastReadResult r = Decode(png);
    EXPECT_TRUE(r.image.empty());
    return std::make_pair(r.status, r.message);
  };
  std::vector<uint8_t> flipped = good;
  flipped[idat + 8 + 20] ^= 0x40;
  auto r = status_message(flipped);
  EXPECT_EQ(r.first, PngFastReadResult::kError);
  EXPECT_NE(r.second.find("CRC mismatch in chunk 'IDAT'"), std::string::npos) << r.second;
  FixCrc(&flipped, idat);  // a consistent chunk around a damaged zlib stream
  r = status_message(flipped);
  EXPECT_EQ(r.first, PngFastReadResult::kError);
  EXPECT_NE(r.second.find("corrupt PNG"), std::string::npos) << r.second;
  for (size_t cut : {size_t(20), good.size() / 2, good.size() - 1}) {
    r = status_message(std::vector<uint8_t>(good.begin(), good.begin() + cut));
    EXPECT_EQ(r.first, PngFastReadResult::kError) << cut;
    EXPECT_NE(r.second.find("truncated"), std::string::npos) << r.second;
  }
  const std::vector<uint8_t> bad_filter = HandMadePng(img, 2, 5, 1 << 20);
  r = status_message(bad_filter);
  EXPECT_EQ(r.first, PngFastReadResult::kError);
  EXPECT_NE(r.second.find("filter type 5"), std::string::npos) << r.second;
  // Through ReadColorImage: InputError naming the file.
  testing::TempDir d;
  const std::string path = d / "corrupt.png";
  WriteFileAtomic(path, flipped.data(), flipped.size());
  try {
    ReadColorImage(path);
    FAIL() << "no error for a corrupt PNG";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadColorImage(d / "missing.png"), InputError);
  const std::string text = d / "text.png";
  WriteFileAtomic(text, std::string("not an image at all"));
  EXPECT_THROW(ReadColorImage(text), InputError);
  const std::string empty = d / "empty.png";
  WriteFileAtomic(empty, std::string());
  EXPECT_THROW(ReadColorImage(empty), InputError);
}

// 16-bit depth PNGs: the fast path must give what cv::imread(IMREAD_ANYDEPTH) gives, on the
// shared sessions' real depth images and on synthetic ones written with every filter choice.
TEST(ReadDepthPng16, EqualsOpenCv) {
  testing::TempDir d;
  std::vector<std::string> files;
  for (const char* set : {"tum_fr1_desk_9frames", "open3d_testdata_rgbd"}) {
    const std::string root = testing::SharedDataset(set);
    if (root.empty()) continue;
    for (const auto& e : std::filesystem::directory_iterator(root + "/depth"))
      if (e.path().extension() == ".png") files.push_back(e.path().string());
  }
  std::mt19937 rng(3);
  for (int k = 0; k < 4; ++k) {
    cv::Mat m(37 + k, 53 + 3 * k, CV_16UC1);
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x)
        m.at<uint16_t>(y, x) = uint16_t(k == 0 ? rng() : 1000 + 17 * x + 5 * y + rng() % 9);
    const std::string path = d / ("synthetic" + std::to_string(k) + ".png");
    ASSERT_TRUE(cv::imwrite(path, m, {cv::IMWRITE_PNG_COMPRESSION, k * 3}));
    files.push_back(path);
  }
  for (const std::string& f : files) {
    SCOPED_TRACE(f);
    const cv::Mat want = cv::imread(f, cv::IMREAD_ANYDEPTH), got = ReadDepthPng16(f);
    ASSERT_EQ(got.type(), CV_16UC1);
    ASSERT_EQ(want.size(), got.size());
    EXPECT_EQ(cv::norm(want, got, cv::NORM_INF), 0.0);
  }
}

// A header's size is refused before anything of that size is allocated, and a JPEG cut short is
// an error (cv::imdecode would return an image with grey rows).
TEST(ReadColorImage, SizeLimitsAndTruncatedJpeg) {
  const cv::Mat img = TestImage(40, 60, 3, 9);
  std::vector<uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", img, png));
  EXPECT_EQ(DecodePngFast(png.data(), png.size(), 60 * 40).status, PngFastReadResult::kOk);
  const PngFastReadResult small = DecodePngFast(png.data(), png.size(), 60 * 40 - 1);
  EXPECT_EQ(small.status, PngFastReadResult::kError);
  EXPECT_NE(small.message.find("more than the limit"), std::string::npos) << small.message;
  std::vector<uint8_t> jpg;
  ASSERT_TRUE(cv::imencode(".jpg", img, jpg));
  EXPECT_EQ(CheckJpegStream(jpg.data(), jpg.size()), "");
  EXPECT_NE(CheckJpegStream(jpg.data(), jpg.size(), 100).find("limit"), std::string::npos);
  for (size_t cut : {jpg.size() / 2, jpg.size() - 2}) {
    const std::string why = CheckJpegStream(jpg.data(), cut);
    EXPECT_NE(why.find("JPEG"), std::string::npos) << cut;
    EXPECT_FALSE(cv::imdecode(std::vector<uint8_t>(jpg.begin(), jpg.begin() + cut), cv::IMREAD_COLOR).empty())
        << "cv::imdecode now refuses a truncated JPEG itself";
  }
  testing::TempDir d;
  const std::string path = d / "cut.jpg";
  WriteFileAtomic(path, jpg.data(), jpg.size() / 2);
  try {
    ReadColorImage(path);
    FAIL() << "no error for a truncated JPEG";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(TempFiles, NamesOfAtomicWrites) {
  EXPECT_TRUE(IsTempFileName("000001.feat.tmp.4242.7"));
  EXPECT_TRUE(IsTempFileName("manifest.yaml.tmp.1.0"));
  EXPECT_FALSE(IsTempFileName("000001.feat"));
  EXPECT_FALSE(IsTempFileName("notes.tmp.txt"));
  EXPECT_FALSE(IsTempFileName(".tmp.1.2"));
  EXPECT_FALSE(IsTempFileName("a.tmp.1."));
  testing::TempDir d;
  testing::WriteText(d / "sub/keep.txt", "x");
  testing::WriteText(d / "sub/keep.txt.tmp.99.3", "partial");
  testing::WriteText(d / "top.bin.tmp.99.4", "partial");
  EXPECT_EQ(RemoveTempFiles(d.path(), false), 1u);
  EXPECT_EQ(RemoveTempFiles(d.path()), 1u);
  EXPECT_TRUE(FileExists(d / "sub/keep.txt"));
}

}  // namespace
}  // namespace recon
