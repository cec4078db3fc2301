#include "pipeline/io/artifact.h"

#include <libdeflate.h>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {

uint64_t Fnv1a64(const void* data, size_t size) {
  const uint8_t* p = static_cast<const uint8_t*>(data);
  uint64_t h = 1469598103934665603ULL;
  for (size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 1099511628211ULL;
  }
  return h;
}

uint64_t ArtifactChecksumOf(uint32_t kind, const void* data, size_t size) {
  if (kind == kChecksumCrc32) return libdeflate_crc32(0, data, size);
  RECON_CHECK(kind == kChecksumFnv1a64);
  return Fnv1a64(data, size);
}

std::array<uint8_t, kArtifactHeaderBytes> ArtifactWriter::Header(uint64_t record_count) const {
  std::array<uint8_t, kArtifactHeaderBytes> h{};
  const uint32_t kind = kChecksumCrc32;
  const uint64_t size = buf_.size(), sum = ArtifactChecksumOf(kind, buf_.data(), buf_.size());
  std::memcpy(h.data(), magic_, 8);
  std::memcpy(h.data() + 8, &version_, 4);
  std::memcpy(h.data() + 12, &kind, 4);
  std::memcpy(h.data() + 16, &record_count, 8);
  std::memcpy(h.data() + 24, &size, 8);
  std::memcpy(h.data() + 32, &sum, 8);
  return h;
}

std::string ArtifactWriter::WriteTo(const std::string& path, uint64_t record_count) const {
  const std::array<uint8_t, kArtifactHeaderBytes> h = Header(record_count);
  WriteFileAtomic(path, h.data(), h.size(), buf_.data(), buf_.size());
  Sha256 digest;
  digest.Update(h.data(), h.size());
  digest.Update(buf_.data(), buf_.size());
  return digest.HexDigest();
}

static std::string Printable(const uint8_t* p, size_t n) {
  std::string s;
  for (size_t i = 0; i < n; ++i) s += (p[i] >= 32 && p[i] < 127) ? char(p[i]) : '?';
  return s;
}

ArtifactReader::ArtifactReader(const std::string& path, const char magic[8], uint32_t max_supported_version)
    : data_(ReadFileBytes(path)), path_(path) {
  Validate(magic, max_supported_version);
}

ArtifactReader::ArtifactReader(std::vector<uint8_t> bytes, const std::string& path, const char magic[8],
                               uint32_t max_supported_version)
    : data_(std::move(bytes)), path_(path) {
  Validate(magic, max_supported_version);
}

void ArtifactReader::Validate(const char magic[8], uint32_t max_version) {
  if (data_.size() < kArtifactHeaderBytes)
    throw InputError(path_, "truncated: " + std::to_string(data_.size()) + " bytes, shorter than the " +
                                std::to_string(kArtifactHeaderBytes) + "-byte header");
  if (std::memcmp(data_.data(), magic, 8) != 0)
    throw InputError(path_, "wrong magic '" + Printable(data_.data(), 8) + "', expected '" +
                                Printable(reinterpret_cast<const uint8_t*>(magic), 8) + "'");
  uint64_t size = 0, sum = 0;
  uint32_t kind = 0;
  std::memcpy(&version_, data_.data() + 8, 4);
  std::memcpy(&kind, data_.data() + 12, 4);
  std::memcpy(&count_, data_.data() + 16, 8);
  std::memcpy(&size, data_.data() + 24, 8);
  std::memcpy(&sum, data_.data() + 32, 8);
  if (version_ == 0 || version_ > max_version)
    throw InputError(path_, "schema version " + std::to_string(version_) + " is not supported (this build reads 1.." +
                                std::to_string(max_version) + "; written by a newer rgbd-recon?)");
  const uint64_t have = data_.size() - kArtifactHeaderBytes;
  if (have < size)
    throw InputError(path_,
                     "truncated: payload has " + std::to_string(have) + " of " + std::to_string(size) + " bytes");
  if (have > size)
    throw InputError(path_, "corrupt: " + std::to_string(have - size) + " bytes after the declared payload");
  if (kind != kChecksumFnv1a64 && kind != kChecksumCrc32)
    throw InputError(path_, "unknown checksum kind " + std::to_string(kind) + " (written by a newer rgbd-recon?)");
  if (ArtifactChecksumOf(kind, data_.data() + kArtifactHeaderBytes, size) != sum)
    throw InputError(path_, "corrupt: payload checksum mismatch");
}

void ArtifactReader::Need(size_t n) const {
  if (pos_ + n > data_.size())
    throw InputError(path_, "corrupt: record data ends early at byte " + std::to_string(pos_) + " (needs " +
                                std::to_string(n) + " more)");
}

std::string ArtifactReader::GetString() {
  const uint32_t n = Get<uint32_t>();
  Need(n);
  std::string s(reinterpret_cast<const char*>(data_.data() + pos_), n);
  pos_ += n;
  return s;
}

void ArtifactReader::ExpectEnd() const {
  if (!AtEnd()) throw InputError(path_, "corrupt: " + std::to_string(data_.size() - pos_) + " unread payload bytes");
}

uint64_t ArtifactReader::RecordCount(size_t min_record_bytes) const {
  const uint64_t left = data_.size() - pos_;
  if (min_record_bytes > 0 && count_ > left / min_record_bytes)
    throw InputError(path_, "corrupt: " + std::to_string(count_) + " records of at least " +
                                std::to_string(min_record_bytes) + " bytes do not fit in the " + std::to_string(left) +
                                " payload bytes left");
  return count_;
}

}  // namespace recon
