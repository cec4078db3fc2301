// Depth EXR files (io/exr_depth.h) that other tools read right: our writer's one "Y" channel comes
// back bit for bit through our reader, OpenEXR's C++ reader and OpenCV's cv::imread (OPENCV_IO_ENABLE_OPENEXR),
// with "units" and "frame" in the header; our reader takes a float EXR that OpenCV wrote (grey or
// BGR) and files whose depth channel is "Z" (older versions) or "depth", and names the channels it
// looks for when a file has none of them.
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfRgbaFile.h>
#include <ImfStringAttribute.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/core/error.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// Before the first imread: OpenCV reads the variable once.
const bool kExrEnabled = [] { return setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 1) == 0; }();

cv::Mat Ramp() {
  cv::Mat d(37, 53, CV_32FC1);
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) d.at<float>(y, x) = 0.3f + 0.0137f * x + 0.071f * y;
  d.at<float>(5, 7) = 0;  // invalid
  return d;
}

bool SameBits(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

void WriteChannels(const std::string& path, const cv::Mat& d, const std::vector<std::string>& channels) {
  Imf::Header h(d.cols, d.rows);
  for (const auto& c : channels) h.channels().insert(c, Imf::Channel(Imf::FLOAT));
  Imf::OutputFile f(path.c_str(), h);
  Imf::FrameBuffer fb;
  for (const auto& c : channels)
    fb.insert(c,
              Imf::Slice(Imf::FLOAT, const_cast<char*>(reinterpret_cast<const char*>(d.ptr<float>())), 4, 4 * d.cols));
  f.setFrameBuffer(fb);
  f.writePixels(d.rows);
}

// The header's last attribute is "units" (attributes are in name order), value "m", then the end byte.
size_t HeaderEnd(const std::string& exr) {
  const std::string units("units\0string\0\1\0\0\0m\0", 19);
  const size_t at = exr.find(units);
  return at == std::string::npos ? exr.size() : at + units.size();
}

// Through OpenEXR's C++ scanline reader (its own zlib inflate and predictor), not ours.
cv::Mat ReadWithOpenExr(const std::string& path) {
  Imf::InputFile f(path.c_str());
  const Imath::Box2i dw = f.header().dataWindow();
  cv::Mat d(dw.max.y - dw.min.y + 1, dw.max.x - dw.min.x + 1, CV_32FC1, cv::Scalar(-1));
  Imf::FrameBuffer fb;
  fb.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(d.ptr<float>()), 4, 4 * d.cols));
  f.setFrameBuffer(fb);
  f.readPixels(dw.min.y, dw.max.y);
  return d;
}

TEST(IoExrDepth, OurFileReadsAsMetresInOurReaderAndInOpenCv) {
  ASSERT_TRUE(kExrEnabled);
  testing::TempDir dir;
  const std::string path = dir / "d.exr";
  const cv::Mat d = Ramp();
  // The hash of the bytes encoded in memory is the written file's; the header (up to the chunk
  // offset table) is byte for byte the one OpenEXR writes for the same image and attributes.
  const std::string sha = WriteDepthExr(path, d);
  EXPECT_EQ(sha, Sha256File(path));
  {
    Imf::Header h(d.cols, d.rows);
    h.compression() = Imf::ZIP_COMPRESSION;
    h.channels().insert("Y", Imf::Channel(Imf::FLOAT));
    h.insert("units", Imf::StringAttribute("m"));
    h.insert("frame", Imf::StringAttribute("depth along the colour camera's optical axis, registered to the "
                                           "colour image; 0 = invalid"));
    Imf::OutputFile f((dir / "direct.exr").c_str(), h);
    Imf::FrameBuffer fb;
    fb.insert("Y",
              Imf::Slice(Imf::FLOAT, const_cast<char*>(reinterpret_cast<const char*>(d.ptr<float>())), 4, 4 * d.cols));
    f.setFrameBuffer(fb);
    f.writePixels(d.rows);
  }
  const std::string ours = ReadFileToString(path), direct = ReadFileToString(dir / "direct.exr");
  const size_t header_end = HeaderEnd(direct);
  ASSERT_LT(header_end, direct.size());
  EXPECT_EQ(ours.substr(0, header_end), direct.substr(0, header_end));
  EXPECT_TRUE(SameBits(ReadWithOpenExr(path), d));
  EXPECT_TRUE(SameBits(ReadDepthExr(path), d));
  const cv::Mat cv_read = cv::imread(path, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(cv_read.empty()) << "OpenCV built without OpenEXR?";
  EXPECT_TRUE(SameBits(cv_read, d)) << "OpenCV must read the depth channel as metres";
  Imf::InputFile f(path.c_str());
  const Imf::ChannelList& ch = f.header().channels();
  ASSERT_NE(ch.findChannel("Y"), nullptr);
  int channels = 0;
  for (auto it = ch.begin(); it != ch.end(); ++it) ++channels;
  EXPECT_EQ(channels, 1);
  const auto* units = f.header().findTypedAttribute<Imf::StringAttribute>("units");
  ASSERT_NE(units, nullptr);
  EXPECT_EQ(units->value(), "m");
  const auto* frame = f.header().findTypedAttribute<Imf::StringAttribute>("frame");
  ASSERT_NE(frame, nullptr);
  EXPECT_NE(frame->value().find("colour camera"), std::string::npos);
}

// Chunks that do not shrink are stored raw (noise), next to deflated ones (a smooth band), in an
// image whose last chunk is partial and whose rows are a view with padding: every reader gets the bits.
TEST(IoExrDepth, RawAndDeflatedChunksReadBackInEveryReader) {
  ASSERT_TRUE(kExrEnabled);
  testing::TempDir dir;
  cv::Mat padded(45, 80, CV_32FC1);
  cv::RNG rng(7);
  for (int y = 0; y < padded.rows; ++y)
    for (int x = 0; x < padded.cols; ++x) {
      uint32_t bits = static_cast<uint32_t>(rng.next());
      float v;
      std::memcpy(&v, &bits, 4);
      if (!std::isfinite(v)) v = 1.5f;
      padded.at<float>(y, x) = y < 16 ? v : 0.5f + 0.001f * (x + y);
    }
  const cv::Mat d = padded(cv::Rect(3, 0, 71, 45));  // not continuous
  const std::string path = dir / "mixed.exr";
  WriteDepthExr(path, d);
  EXPECT_TRUE(SameBits(ReadDepthExr(path), d));
  EXPECT_TRUE(SameBits(ReadWithOpenExr(path), d));
  EXPECT_TRUE(SameBits(cv::imread(path, cv::IMREAD_UNCHANGED), d));
  // The noise chunk is stored raw: its 16 rows x 71 x 4 bytes follow the first chunk's header.
  const std::string bytes = ReadFileToString(path);
  int32_t size0 = 0;
  const size_t at = HeaderEnd(bytes) + 3 * 8 + 4;  // 3 chunk offsets, the chunk's y
  ASSERT_LT(at + 4, bytes.size());
  std::memcpy(&size0, bytes.data() + at, 4);
  EXPECT_EQ(size0, 16 * 71 * 4);
}

// Level 0 (stages.extract_frames.exr_compression: 0) stores every chunk raw: the file is the header,
// the offsets and the chunks' pixels, and every reader gets the bits.
TEST(IoExrDepth, StoredChunksAtLevelZeroReadBackInEveryReader) {
  ASSERT_TRUE(kExrEnabled);
  testing::TempDir dir;
  cv::Mat d(45, 71, CV_32FC1);
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) d.at<float>(y, x) = (x + y) % 7 == 0 ? 0.0f : 0.5f + 0.001f * (x + y);
  const std::string stored = dir / "stored.exr", packed = dir / "packed.exr";
  WriteDepthExr(stored, d, 0);
  WriteDepthExr(packed, d);
  EXPECT_TRUE(SameBits(ReadDepthExr(stored), d));
  EXPECT_TRUE(SameBits(ReadWithOpenExr(stored), d));
  EXPECT_TRUE(SameBits(cv::imread(stored, cv::IMREAD_UNCHANGED), d));
  const std::string bytes = ReadFileToString(stored);
  const size_t chunks = 3;  // 16 + 16 + 13 rows
  EXPECT_EQ(bytes.size(), HeaderEnd(bytes) + chunks * 8 + chunks * 8 + d.total() * 4);
  EXPECT_LT(ReadFileToString(packed).size(), bytes.size() / 2);
}

TEST(IoExrDepth, ReadsFloatExrWrittenByOpenCv) {
  testing::TempDir dir;
  const cv::Mat d = Ramp();
  ASSERT_TRUE(cv::imwrite(dir / "grey.exr", d));
  EXPECT_TRUE(SameBits(ReadDepthExr(dir / "grey.exr"), d));
  cv::Mat bgr;
  cv::merge(std::vector<cv::Mat>{d * 0, d * 0, d}, bgr);  // depth in red, as a tool might write it
  ASSERT_TRUE(cv::imwrite(dir / "bgr.exr", bgr));
  EXPECT_TRUE(SameBits(ReadDepthExr(dir / "bgr.exr"), d));
}

TEST(IoExrDepth, ReadsZAndDepthChannelsAndNamesWhatItLooksFor) {
  testing::TempDir dir;
  const cv::Mat d = Ramp();
  for (const char* name : {"Z", "depth"}) {
    WriteChannels(dir / (std::string(name) + ".exr"), d, {name});
    EXPECT_TRUE(SameBits(ReadDepthExr(dir / (std::string(name) + ".exr")), d)) << name;
  }
  WriteChannels(dir / "g.exr", d, {"G"});
  try {
    ReadDepthExr(dir / "g.exr");
    FAIL() << "a file without a depth channel must be rejected";
  } catch (const InputError& e) {
    const std::string what = e.what();
    for (const char* n : {"'Y'", "'Z'", "'depth'", "'R'"}) EXPECT_NE(what.find(n), std::string::npos) << what;
  }
}

// The readers a user reaches for (issue 20): Python's cv2 (OPENCV_IO_ENABLE_OPENEXR) and imageio
// must give our float32 metres bit for bit, OpenEXR's RGBA interface (what viewers use) the same
// depth in half precision. (With a lone "Z", the files of earlier versions, cv2 and imageio read zeros.)
TEST(IoExrDepth, PythonCv2AndImageioAndTheOpenExrRgbaInterfaceReadMetres) {
  testing::TempDir dir;
  const std::string path = dir / "d.exr";
  const cv::Mat d = Ramp();
  WriteDepthExr(path, d);

  Imf::RgbaInputFile rgba(path.c_str());
  const Imath::Box2i dw = rgba.dataWindow();
  ASSERT_EQ(dw.max.x - dw.min.x + 1, d.cols);
  std::vector<Imf::Rgba> px(d.total());
  rgba.setFrameBuffer(px.data(), 1, d.cols);
  rgba.readPixels(dw.min.y, dw.max.y);
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const float want = d.at<float>(y, x), got = px[y * d.cols + x].r;
      ASSERT_NEAR(got, want, want / 1024) << "RGBA interface at " << x << "," << y;  // half: 11-bit mantissa
      ASSERT_EQ(got, float(px[y * d.cols + x].g)) << "a lone Y is grey: R = G = B";
    }

  std::string out;
  if (testing::RunCommand("/usr/bin/python3 -c 'import cv2, imageio, numpy' 2>&1", &out) != 0) {
    std::printf("SKIPPED: /usr/bin/python3 lacks cv2, imageio or numpy (%s); Python readers not checked\n",
                out.c_str());
    return;
  }
  const std::string script = dir / "read.py";
  testing::WriteText(script,
                     "import sys, numpy as np, cv2, imageio\n"
                     "np.asarray(cv2.imread(sys.argv[1], cv2.IMREAD_UNCHANGED), np.float32).tofile(sys.argv[2])\n"
                     "np.asarray(imageio.imread(sys.argv[1]), np.float32).tofile(sys.argv[3])\n");
  ASSERT_EQ(testing::RunCommand("OPENCV_IO_ENABLE_OPENEXR=1 /usr/bin/python3 " + script + " " + path + " " +
                                    (dir / "cv2.f32") + " " + (dir / "imageio.f32") + " 2>&1",
                                &out),
            0)
      << out;
  for (const char* reader : {"cv2", "imageio"}) {
    const std::string raw = testing::ReadText(dir / (std::string(reader) + ".f32"));
    ASSERT_EQ(raw.size(), d.total() * sizeof(float)) << reader << " read another shape or channel count";
    const cv::Mat read(d.rows, d.cols, CV_32FC1, const_cast<char*>(raw.data()));
    EXPECT_TRUE(SameBits(read, d)) << reader << " must read our depth channel as float metres";
  }
}

// Regression (exr_fuzz): a header whose data window claims more pixels than the limit, or than the
// file's bytes can hold, is refused before the image is allocated, naming the file.
TEST(IoExrDepth, RefusesADataWindowLargerThanTheFileOrTheLimit) {
  testing::TempDir dir;
  const std::string good = dir.path() + "/good.exr";
  WriteDepthExr(good, Ramp());
  const std::string bytes = testing::ReadText(good);
  const size_t at = bytes.find(std::string("dataWindow\0box2i\0", 17));
  ASSERT_NE(at, std::string::npos);
  for (const int side : {4000, 9000, 60000}) {
    std::string claimed = bytes;
    const int32_t box[4] = {0, 0, side - 1, side - 1};
    std::memcpy(&claimed[at + 17 + 4], box, sizeof(box));
    const std::string path = dir.path() + "/claims_" + std::to_string(side) + ".exr";
    testing::WriteText(path, claimed);
    try {
      ReadDepthExr(path);
      ADD_FAILURE() << side << " x " << side << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("data window"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(ReadDepthExr(good).size(), Ramp().size());
}

}  // namespace
}  // namespace recon
