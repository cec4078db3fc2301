// Binary artifacts, manifests, EXR depth and the frame index: round trips, and the documented
// errors for truncated, wrong-magic, newer-version and corrupted files.
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfTiledOutputFile.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/error.h"
#include "pipeline/io/artifact.h"
#include "pipeline/io/depth_cache.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/manifest.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

const char kMagic[8] = {'R', 'C', 'T', 'E', 'S', 'T', '0', '1'};

std::string WriteSample(const std::string& path, uint32_t version = 1) {
  ArtifactWriter w(kMagic, version);
  w.Put<uint32_t>(7);
  w.Put<double>(-1.25);
  w.PutString("hello");
  return w.WriteTo(path, 1);
}

std::string ErrorReading(const std::string& path) {
  try {
    ArtifactReader r(path, kMagic, 1);
    r.Get<uint32_t>();
    r.Get<double>();
    r.GetString();
    r.ExpectEnd();
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path);
    return e.reason();
  }
  return "";
}

TEST(Artifact, RoundTrip) {
  testing::TempDir d;
  const std::string digest = WriteSample(d / "a.bin");
  EXPECT_EQ(digest, Sha256File(d / "a.bin"));
  ArtifactReader r(d / "a.bin", kMagic, 1);
  EXPECT_EQ(r.version(), 1u);
  EXPECT_EQ(r.record_count(), 1u);
  EXPECT_EQ(r.Get<uint32_t>(), 7u);
  EXPECT_EQ(r.Get<double>(), -1.25);
  EXPECT_EQ(r.GetString(), "hello");
  EXPECT_TRUE(r.AtEnd());
  EXPECT_FALSE(FileExists(d / "a.bin.tmp"));
}

TEST(Artifact, DocumentedErrors) {
  testing::TempDir d;
  const std::string p = d / "a.bin";
  WriteSample(p);
  const std::string good = ReadFileToString(p);
  // Truncated.
  WriteFileAtomic(p, good.substr(0, good.size() - 3));
  EXPECT_NE(ErrorReading(p).find("truncated"), std::string::npos);
  WriteFileAtomic(p, good.substr(0, 10));
  EXPECT_NE(ErrorReading(p).find("truncated"), std::string::npos);
  // Wrong magic.
  std::string bad = good;
  bad[0] = 'X';
  WriteFileAtomic(p, bad);
  EXPECT_NE(ErrorReading(p).find("wrong magic 'XCTEST01', expected 'RCTEST01'"), std::string::npos) << ErrorReading(p);
  // Newer version.
  WriteSample(p, 2);
  EXPECT_NE(ErrorReading(p).find("schema version 2 is not supported"), std::string::npos) << ErrorReading(p);
  // Flipped payload byte.
  bad = good;
  bad[kArtifactHeaderBytes + 2] ^= 0x10;
  WriteFileAtomic(p, bad);
  EXPECT_NE(ErrorReading(p).find("checksum mismatch"), std::string::npos);
  // Trailing garbage.
  WriteFileAtomic(p, good + "zz");
  EXPECT_NE(ErrorReading(p).find("corrupt"), std::string::npos);
  // Missing.
  EXPECT_NE(ErrorReading(d / "none.bin").find("cannot open"), std::string::npos);
}

TEST(Artifact, ChecksumKinds) {
  testing::TempDir d;
  const std::string p = d / "a.bin";
  WriteSample(p);
  std::string bytes = ReadFileToString(p);
  uint32_t kind = 99;
  uint64_t sum = 0;
  std::memcpy(&kind, bytes.data() + 12, 4);
  std::memcpy(&sum, bytes.data() + 32, 8);
  const char* payload = bytes.data() + kArtifactHeaderBytes;
  const size_t n = bytes.size() - kArtifactHeaderBytes;
  EXPECT_EQ(kind, uint32_t{kChecksumCrc32});  // what writers write
  EXPECT_EQ(sum, ArtifactChecksumOf(kChecksumCrc32, payload, n));
  EXPECT_LT(sum, uint64_t{1} << 32);
  // A file written before CRC-32 (kind 0, FNV-1a 64) still reads, and its checksum is checked.
  const uint32_t fnv_kind = kChecksumFnv1a64;
  uint64_t fnv = Fnv1a64(payload, n);
  std::memcpy(&bytes[12], &fnv_kind, 4);
  std::memcpy(&bytes[32], &fnv, 8);
  WriteFileAtomic(p, bytes);
  ArtifactReader r(p, kMagic, 1);
  EXPECT_EQ(r.Get<uint32_t>(), 7u);
  EXPECT_EQ(r.Get<double>(), -1.25);
  EXPECT_EQ(r.GetString(), "hello");
  fnv ^= 1;
  std::memcpy(&bytes[32], &fnv, 8);
  WriteFileAtomic(p, bytes);
  EXPECT_NE(ErrorReading(p).find("checksum mismatch"), std::string::npos);
  const uint32_t unknown = 2;
  std::memcpy(&bytes[12], &unknown, 4);
  WriteFileAtomic(p, bytes);
  EXPECT_NE(ErrorReading(p).find("unknown checksum kind 2"), std::string::npos) << ErrorReading(p);
}

TEST(Artifact, ReaderBoundsChecked) {
  testing::TempDir d;
  WriteSample(d / "a.bin");
  ArtifactReader r(d / "a.bin", kMagic, 1);
  r.Get<uint32_t>();
  r.Get<double>();
  r.GetString();
  EXPECT_THROW(r.Get<uint64_t>(), InputError);
}

TEST(Sha256, KnownVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  std::string million(1000000, 'a');
  EXPECT_EQ(Sha256Hex(million), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  Sha256 inc;  // incremental == one shot, across block boundaries
  for (int i = 0; i < 1000; ++i) inc.Update(million.data(), 1000);
  EXPECT_EQ(inc.HexDigest(), Sha256Hex(million));
}

TEST(Manifest, RoundTripAndFreshness) {
  testing::TempDir d;
  Manifest m;
  m.stage = "extract_frames";
  m.producer_version = "v1";
  m.config_hash = "abc";
  m.inputs["source"] = "d1";
  m.outputs["f.bin"] = WriteSample(d / "f.bin");
  m.counts["frames"] = 3;
  m.timings_s["total"] = 0.5;
  WriteManifest(d.path(), &m);
  const Manifest r = ReadManifest(d.path());
  EXPECT_EQ(r.digest, m.digest);
  EXPECT_EQ(r.counts.at("frames"), 3);
  EXPECT_EQ(r.inputs.at("source"), "d1");
  EXPECT_EQ(CheckFreshness(d.path(), "v1", "abc", {{"source", "d1"}}).state, Freshness::kUpToDate);
  // The options and tool versions in clear round-trip and stay out of the digest (config_hash covers them).
  m.options_yaml = "detector: surf\nthresholds: {hessian: 100}";
  m.tools = ToolVersions();
  const std::string digest = m.digest;
  WriteManifest(d.path(), &m);
  EXPECT_EQ(m.digest, digest);
  const Manifest o = ReadManifest(d.path());
  EXPECT_EQ(YAML::Load(o.options_yaml)["thresholds"]["hessian"].as<int>(), 100);
  EXPECT_EQ(o.tools, m.tools);
  for (const char* k : {"opencv", "eigen", "ceres", "pcl", "compiler"}) EXPECT_FALSE(o.tools.at(k).empty()) << k;
  EXPECT_EQ(o.tools.at("opencv").substr(0, 2), "4.");
  EXPECT_NE(ReadFileToString(d / "manifest.yaml").find("options:\n  detector: surf\n"), std::string::npos);
  EXPECT_EQ(CheckFreshness(d.path(), "v2", "abc", {{"source", "d1"}}).reason, "producer version changed (v1 -> v2)");
  EXPECT_EQ(CheckFreshness(d.path(), "v1", "abd", {{"source", "d1"}}).reason, "configuration changed");
  EXPECT_EQ(CheckFreshness(d.path(), "v1", "abc", {{"source", "d2"}}).reason, "input 'source' changed");
  // Content verification notices a modified output; the plain check notices a missing one.
  WriteSample(d / "f.bin", 1);
  WriteFileAtomic(d / "f.bin", std::string("changed"));
  EXPECT_EQ(CheckFreshness(d.path(), "v1", "abc", {{"source", "d1"}}, true).reason, "output 'f.bin' modified");
  std::remove((d / "f.bin").c_str());
  EXPECT_EQ(CheckFreshness(d.path(), "v1", "abc", {{"source", "d1"}}).reason, "output 'f.bin' missing");
  EXPECT_EQ(CheckFreshness(d / "empty", "v1", "abc", {}).state, Freshness::kMissing);
}

TEST(Manifest, FlippedDigestByteIsReported) {
  testing::TempDir d;
  Manifest m;
  m.stage = "s";
  m.producer_version = "v";
  m.config_hash = "c";
  WriteManifest(d.path(), &m);
  std::string text = ReadFileToString(d / "manifest.yaml");
  const size_t at = text.find("digest: ") + 8;
  text[at] = text[at] == 'a' ? 'b' : 'a';
  WriteFileAtomic(d / "manifest.yaml", text);
  try {
    ReadManifest(d.path());
    FAIL() << "corrupt manifest accepted";
  } catch (const InputError& e) {
    EXPECT_NE(e.reason().find("does not match its content"), std::string::npos) << e.what();
    EXPECT_EQ(e.path(), d / "manifest.yaml");
  }
  const FreshnessReport f = CheckFreshness(d.path(), "v", "c", {});
  EXPECT_EQ(f.state, Freshness::kStale);
  EXPECT_NE(f.reason.find("corrupt manifest"), std::string::npos);
}

TEST(ExrDepth, RoundTripIsBitExact) {
  testing::TempDir d;
  cv::Mat depth(37, 53, CV_32FC1);
  cv::RNG rng(3);
  rng.fill(depth, cv::RNG::UNIFORM, 0.0, 9.0);
  depth.at<float>(0, 0) = 0.0f;
  depth.at<float>(1, 1) = 1e-7f;
  depth.at<float>(2, 2) = std::numeric_limits<float>::quiet_NaN();
  WriteDepthExr(d / "d.exr", depth);
  const cv::Mat back = ReadDepthExr(d / "d.exr");
  ASSERT_EQ(back.size(), depth.size());
  ASSERT_EQ(back.type(), CV_32FC1);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const float a = depth.at<float>(v, u), b = back.at<float>(v, u);
      if (std::isnan(a))
        EXPECT_TRUE(std::isnan(b));
      else
        ASSERT_EQ(a, b) << u << "," << v;
    }
}

// The core-API reader (with its direct libdeflate path for one-channel ZIP / ZIPS files) gives
// the C++ API's pixels bit for bit, for every lossless compression, sizes that leave a partial
// last chunk, and values of every kind (NaN, infinities, denormals); random bit patterns make the
// chunks incompressible, so OpenEXR stores them raw.
TEST(ExrDepth, FastReaderMatchesTheCppApi) {
  testing::TempDir d;
  cv::RNG rng(9);
  cv::Mat smooth(67, 101, CV_32FC1), noise(67, 101, CV_32FC1);
  for (int v = 0; v < smooth.rows; ++v)    // a tilted plane quantised like Kinect depth (1/5000 m),
    for (int u = 0; u < smooth.cols; ++u)  // a hole of zeros: compressible
      smooth.at<float>(v, u) = u > 60 && v > 30 ? 0.f : std::round((1.0f + 0.004f * u + 0.002f * v) * 5000.f) / 5000.f;
  smooth.at<float>(0, 0) = std::numeric_limits<float>::quiet_NaN();
  smooth.at<float>(1, 0) = std::numeric_limits<float>::infinity();
  smooth.at<float>(2, 0) = -std::numeric_limits<float>::infinity();
  smooth.at<float>(3, 0) = std::numeric_limits<float>::denorm_min();
  smooth.at<float>(66, 100) = 0.f;
  for (int v = 0; v < noise.rows; ++v)
    for (int u = 0; u < noise.cols; ++u) {
      const uint32_t bits = rng.next();
      std::memcpy(&noise.at<float>(v, u), &bits, 4);
    }
  const std::pair<Imf::Compression, const char*> kinds[] = {{Imf::NO_COMPRESSION, "none"},
                                                            {Imf::RLE_COMPRESSION, "rle"},
                                                            {Imf::ZIPS_COMPRESSION, "zips"},
                                                            {Imf::ZIP_COMPRESSION, "zip"},
                                                            {Imf::PIZ_COMPRESSION, "piz"}};
  for (const auto& [compression, label] : kinds) {
    for (cv::Mat* src : {&smooth, &noise}) {
      const std::string path = d / (std::string(label) + (src == &noise ? "_noise.exr" : ".exr"));
      {
        Imf::Header h(src->cols, src->rows);
        h.compression() = compression;
        h.channels().insert("Z", Imf::Channel(Imf::FLOAT));
        Imf::OutputFile f(path.c_str(), h);
        Imf::FrameBuffer fb;
        fb.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(src->ptr<float>()), 4, 4 * src->cols));
        f.setFrameBuffer(fb);
        f.writePixels(src->rows);
      }
      cv::Mat ref(src->size(), CV_32FC1, cv::Scalar(-7));
      {
        Imf::InputFile f(path.c_str());
        Imf::FrameBuffer fb;
        fb.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(ref.ptr<float>()), 4, 4 * ref.cols));
        f.setFrameBuffer(fb);
        f.readPixels(0, ref.rows - 1);
      }
      ASSERT_EQ(std::memcmp(ref.data, src->data, src->total() * 4), 0) << path;  // lossless write
      const cv::Mat back = ReadDepthExr(path);
      ASSERT_EQ(back.size(), src->size()) << path;
      EXPECT_EQ(std::memcmp(back.data, ref.data, ref.total() * 4), 0) << path;
    }
  }
  // A damaged ZIP stream is an error naming the file, not wrong pixels.
  std::string bytes = ReadFileToString(d / "zip.exr");
  ASSERT_LT(bytes.size(), smooth.total() * 4 / 2);  // the chunks are compressed, not stored raw
  for (size_t i = bytes.size() / 2; i < bytes.size() / 2 + 64; ++i) bytes[i] = static_cast<char>(bytes[i] ^ 0x5a);
  WriteFileAtomic(d / "zip_bad.exr", bytes);
  try {
    ReadDepthExr(d / "zip_bad.exr");
    FAIL() << "damaged ZIP chunk accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), d / "zip_bad.exr");
  }
}

TEST(ExrDepth, CorruptAndMissing) {
  testing::TempDir d;
  EXPECT_THROW(ReadDepthExr(d / "none.exr"), InputError);
  WriteFileAtomic(d / "bad.exr", std::string("not an exr file at all"));
  try {
    ReadDepthExr(d / "bad.exr");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), d / "bad.exr");
  }
  cv::Mat depth(8, 8, CV_32FC1, cv::Scalar(1.5));
  WriteDepthExr(d / "t.exr", depth);
  const std::string full = ReadFileToString(d / "t.exr");
  WriteFileAtomic(d / "t.exr", full.substr(0, full.size() / 2));
  EXPECT_THROW(ReadDepthExr(d / "t.exr"), InputError);
}

// The core-API reader (exr_fast_read.h) and the C++ fallback for tiled files give the same
// pixels; other channels are ignored; a non-float Z is refused by name.
TEST(ExrDepth, TiledFilesExtraChannelsAndWrongType) {
  testing::TempDir d;
  cv::Mat depth(45, 70, CV_32FC1);
  cv::RNG rng(5);
  rng.fill(depth, cv::RNG::UNIFORM, 0.0, 6.0);
  cv::Mat other(depth.size(), CV_32FC1, cv::Scalar(-1.0));
  auto slice = [](cv::Mat& m) {
    return Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(m.ptr<float>()), sizeof(float), sizeof(float) * m.cols);
  };
  {
    Imf::Header h(depth.cols, depth.rows);
    h.setTileDescription(Imf::TileDescription(16, 16, Imf::ONE_LEVEL));
    h.channels().insert("Z", Imf::Channel(Imf::FLOAT));
    Imf::TiledOutputFile f((d / "tiled.exr").c_str(), h);
    Imf::FrameBuffer fb;
    fb.insert("Z", slice(depth));
    f.setFrameBuffer(fb);
    f.writeTiles(0, f.numXTiles() - 1, 0, f.numYTiles() - 1);
  }
  {
    Imf::Header h(depth.cols, depth.rows);
    h.compression() = Imf::PIZ_COMPRESSION;
    h.channels().insert("A", Imf::Channel(Imf::FLOAT));
    h.channels().insert("Z", Imf::Channel(Imf::FLOAT));
    Imf::OutputFile f((d / "two.exr").c_str(), h);
    Imf::FrameBuffer fb;
    fb.insert("A", slice(other));
    fb.insert("Z", slice(depth));
    f.setFrameBuffer(fb);
    f.writePixels(depth.rows);
  }
  {
    Imf::Header h(8, 8);
    h.channels().insert("Z", Imf::Channel(Imf::HALF));
    Imf::OutputFile f((d / "half.exr").c_str(), h);
    std::vector<uint16_t> px(64, 0x3c00);  // 1.0 in half
    Imf::FrameBuffer fb;
    fb.insert("Z", Imf::Slice(Imf::HALF, reinterpret_cast<char*>(px.data()), 2, 16));
    f.setFrameBuffer(fb);
    f.writePixels(8);
  }
  for (const char* name : {"tiled.exr", "two.exr"}) {
    const cv::Mat back = ReadDepthExr(d / name);
    ASSERT_EQ(back.size(), depth.size()) << name;
    EXPECT_EQ(cv::norm(back, depth, cv::NORM_INF), 0.0) << name;
  }
  try {
    ReadDepthExr(d / "half.exr");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("float32"), std::string::npos) << e.what();
  }
}

// The decoded-depth cache returns the file's pixels, a private copy, notices a rewritten file and
// stops adding entries at its budget; budget 0 keeps nothing.
TEST(DepthCache, CopiesInvalidationAndBudget) {
  testing::TempDir d;
  const std::string a = d / "a.exr", b = d / "b.exr";
  cv::Mat one(30, 40, CV_32FC1, cv::Scalar(1.25)), two(30, 40, CV_32FC1, cv::Scalar(2.5));
  WriteDepthExr(a, one);
  WriteDepthExr(b, two);
  const size_t bytes = one.total() * sizeof(float);
  SetDepthCacheBudget(bytes);  // room for one image
  const cv::Mat first = ReadDepthExrCached(a);
  EXPECT_EQ(DepthCacheBytes(), bytes);
  EXPECT_EQ(cv::norm(first, one, cv::NORM_INF), 0.0);
  const cv::Mat again = ReadDepthExrCached(a);  // a hit shares the cached pixels (no copy)
  EXPECT_EQ(again.data, first.data);
  EXPECT_EQ(cv::norm(again, one, cv::NORM_INF), 0.0);
  const cv::Mat b1 = ReadDepthExrCached(b), b2 = ReadDepthExrCached(b);  // decoded, not added (full)
  EXPECT_EQ(cv::norm(b1, two, cv::NORM_INF), 0.0);
  EXPECT_NE(b1.data, b2.data);
  EXPECT_EQ(DepthCacheBytes(), bytes);
  WriteDepthExr(a, two);  // rewritten: the old entry must not be served
  EXPECT_EQ(cv::norm(ReadDepthExrCached(a), two, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(first, one, cv::NORM_INF), 0.0);  // a dropped entry stays valid for its holders
  EXPECT_THROW(ReadDepthExrCached(d / "missing.exr"), InputError);
  SetDepthCacheBudget(0);
  EXPECT_EQ(cv::norm(ReadDepthExrCached(a), two, cv::NORM_INF), 0.0);
  EXPECT_EQ(DepthCacheBytes(), 0u);
}

TEST(FrameIndex, RoundTrip) {
  testing::TempDir d;
  FrameIndex idx;
  idx.session = "s";
  idx.intrinsics.fx = 517.3;
  idx.intrinsics.distortion = {0.1, 0.2, 0.3, 0.4, 0.5};
  idx.timing.colour_readout_s = 0.03;
  idx.timing.depth_readout_s = 0.0125;
  idx.noise.depth_sigma_coeff_per_m = 0.01;
  for (int i = 0; i < 3; ++i) {
    FrameEntry e;
    e.id = i;
    e.timestamp_ns = 1305031453359684000LL + i;
    e.depth_timestamp_ns = e.timestamp_ns - 15462000LL * (i - 1);
    e.status = i == 1 ? FrameStatus::kNoValidDepth : FrameStatus::kOk;
    e.has_pose = i != 2;
    e.world_from_cam = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d(1, 2, 3).normalized())),
                               Eigen::Vector3d(i, -i, 0.5));
    e.color_file = "color/00000" + std::to_string(i) + ".png";
    e.depth_file = "depth/00000" + std::to_string(i) + ".exr";
    e.content_digest = Sha256Hex(std::to_string(i));
    e.valid_depth_pixels = 1000 * i;
    e.median_depth_m = 1.5f;
    idx.frames.push_back(e);
  }
  WriteFrameIndex(d / "frames.idx", idx);
  const FrameIndex r = ReadFrameIndex(d / "frames.idx");
  EXPECT_EQ(r.session, "s");
  EXPECT_EQ(r.intrinsics, idx.intrinsics);
  EXPECT_EQ(r.timing.colour_readout_s, 0.03);
  EXPECT_EQ(r.timing.depth_readout_s, 0.0125);
  EXPECT_EQ(r.noise.depth_sigma_coeff_per_m, 0.01);
  EXPECT_EQ(r.noise.pixel_sigma_px, 1.0);
  ASSERT_EQ(r.frames.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(r.frames[i].timestamp_ns, idx.frames[i].timestamp_ns);
    EXPECT_EQ(r.frames[i].depth_timestamp_ns, idx.frames[i].depth_timestamp_ns);
    EXPECT_EQ(r.frames[i].status, idx.frames[i].status);
    EXPECT_EQ(r.frames[i].has_pose, idx.frames[i].has_pose);
    EXPECT_TRUE(r.frames[i].world_from_cam.ToMatrix().isApprox(idx.frames[i].world_from_cam.ToMatrix(), 1e-15));
    EXPECT_EQ(r.frames[i].color_file, idx.frames[i].color_file);
    EXPECT_EQ(r.frames[i].content_digest, idx.frames[i].content_digest);
  }
  EXPECT_EQ(r.OkFrames().size(), 2u);
  // A truncated index is reported, not read as garbage.
  const std::string full = ReadFileToString(d / "frames.idx");
  WriteFileAtomic(d / "frames.idx", full.substr(0, full.size() - 20));
  EXPECT_THROW(ReadFrameIndex(d / "frames.idx"), InputError);
}

}  // namespace
}  // namespace recon
