// libFuzzer target: the artifact readers (.feat, .corr, edges.bin, frames.idx). The input is a whole
// file; its header's payload size and CRC-32 are rewritten to match the payload, so mutations reach
// the record parsing behind the checksum instead of all failing it (the magic and version stay as
// mutated; seeds are real artifacts, fuzz/seeds/artifact_fuzz).
#include <cstring>

#include "fuzz/fuzz_file.h"
#include "pipeline/core/error.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/artifact.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/registration/edge_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  if (size >= recon::kArtifactHeaderBytes) {
    const uint32_t kind = recon::kChecksumCrc32;
    const uint64_t payload = size - recon::kArtifactHeaderBytes;
    const uint64_t sum = recon::ArtifactChecksumOf(kind, data + recon::kArtifactHeaderBytes, payload);
    std::memcpy(&bytes[12], &kind, 4);
    std::memcpy(&bytes[24], &payload, 8);
    std::memcpy(&bytes[32], &sum, 8);
  }
  const auto* b = reinterpret_cast<const uint8_t*>(bytes.data());
  const std::string path = recon_fuzz::WriteScratch("artifact", b, bytes.size());
  // Each reader refuses the other kinds' magic at once, so all four see every input.
  auto attempt = [](auto read) {
    try {
      read();
    } catch (const recon::ReconError&) {
    }
  };
  attempt([&] { recon::ReadFeatureFile(path); });
  attempt([&] { recon::ReadFeatureCacheKey(path); });
  attempt([&] { recon::ReadCorrFile(path); });
  attempt([&] { recon::ReadEdgeFile(path); });
  attempt([&] { recon::ReadFrameIndex(path); });
  return 0;
}
