// Depth EXR files (io/exr_depth.h) that other tools read right: our writer's one "Y" channel comes
// back bit for bit through our reader and through OpenCV's cv::imread (OPENCV_IO_ENABLE_OPENEXR),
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

TEST(IoExrDepth, OurFileReadsAsMetresInOurReaderAndInOpenCv) {
  ASSERT_TRUE(kExrEnabled);
  testing::TempDir dir;
  const std::string path = dir / "d.exr";
  const cv::Mat d = Ramp();
  // The hash of the bytes encoded in memory is the written file's, and the file is what OpenEXR
  // writes straight to disk (the same header and pixels through its own file stream).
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
  EXPECT_EQ(sha, Sha256File(dir / "direct.exr"));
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
