// Damaged artifacts whose checksum is right (the fuzzer's view, fuzz/artifact_fuzz.cc): a record
// count no payload can hold is refused naming the file, before it sizes an allocation. Regression
// inputs of the fuzz targets: fuzz/regressions/<target>/.
#include <cstring>
#include <functional>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/artifact.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/registration/edge_file.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

// What artifact_fuzz does to each input: payload size and CRC-32 made to match the payload.
std::string WithValidChecksum(std::string bytes) {
  const uint32_t kind = kChecksumCrc32;
  const uint64_t payload = bytes.size() - kArtifactHeaderBytes;
  const uint64_t sum = ArtifactChecksumOf(kind, bytes.data() + kArtifactHeaderBytes, payload);
  std::memcpy(&bytes[12], &kind, 4);
  std::memcpy(&bytes[24], &payload, 8);
  std::memcpy(&bytes[32], &sum, 8);
  return bytes;
}

std::string WithRecordCount(std::string bytes, uint64_t count) {
  std::memcpy(&bytes[16], &count, 8);
  return WithValidChecksum(bytes);
}

// The InputError message of read(path), "" when it reads.
template <class F> std::string ErrorOf(F read, const std::string& path) {
  try {
    read(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ArtifactReaders, RecordCountsThePayloadCannotHoldAreRefused) {
  testing::TempDir dir;
  PairEdge edge;
  edge.pair = {0, 1};
  PairCorrespondences corr;
  corr.pair = {0, 1};
  corr.matches.resize(3);
  corr.reasons.resize(3);
  FeatureFile feat;
  feat.features.keypoints.resize(2);
  feat.features.depth_m.resize(2);
  feat.features.points_cam.resize(2);
  feat.features.descriptors = cv::Mat::zeros(2, 64, CV_32F);
  FrameIndex index;
  index.intrinsics.width = 4, index.intrinsics.height = 3, index.intrinsics.fx = index.intrinsics.fy = 5;
  index.frames.resize(2);
  const std::string d = dir.path();
  WriteEdgeFile(d + "/edges.bin", {edge, edge});
  WriteCorrFile(d + "/p.corr", corr);
  WriteFeatureFile(d + "/f.feat", feat);
  WriteFrameIndex(d + "/frames.idx", index);
  const std::vector<std::pair<std::string, std::function<void(const std::string&)>>> readers = {
      {"edges.bin", [](const std::string& p) { ReadEdgeFile(p); }},
      {"p.corr", [](const std::string& p) { ReadCorrFile(p); }},
      {"f.feat", [](const std::string& p) { ReadFeatureFile(p); }},
      {"frames.idx", [](const std::string& p) { ReadFrameIndex(p); }}};
  for (const auto& [name, read] : readers) {
    const std::string path = d + "/" + name;
    ASSERT_EQ(ErrorOf(read, path), "") << name;  // as written, it reads
    const std::string good = ReadFileToString(path);
    for (const uint64_t count : {uint64_t(1) << 40, uint64_t(1) << 61, ~uint64_t(0)}) {
      WriteFileAtomic(path, WithRecordCount(good, count));
      const std::string err = ErrorOf(read, path);
      EXPECT_NE(err.find(path), std::string::npos) << name << " count " << count << ": " << err;
      EXPECT_NE(err.find("corrupt"), std::string::npos) << name << " count " << count << ": " << err;
    }
  }
}

// The inputs the fuzzer crashed on (std::length_error from a vector sized by the record count).
TEST(ArtifactReaders, FuzzRegressions) {
  testing::TempDir dir;
  const std::string path = dir.path() + "/edges.bin";
  WriteFileAtomic(path, WithValidChecksum(ReadFileToString(std::string(RECON_SOURCE_DIR) +
                                                           "/fuzz/regressions/artifact_fuzz/edges_record_count")));
  const std::string err = ErrorOf([](const std::string& p) { ReadEdgeFile(p); }, path);
  EXPECT_NE(err.find("corrupt"), std::string::npos) << err;
}

}  // namespace
}  // namespace recon
