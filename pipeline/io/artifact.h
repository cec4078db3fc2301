// Versioned little-endian binary artifacts (DESIGN.md "Data model"; COLMAP-style binary I/O).
//
// Layout of every artifact file (all fields little-endian, fixed width):
//   offset  0  char[8]  magic, one per kind (e.g. "RCFRAMES")
//   offset  8  uint32   schema version of that kind
//   offset 12  uint32   checksum kind: 1 = CRC-32 (the zlib / PNG polynomial) of the payload in the
//                       low 32 bits of the checksum field, high bits 0 (what writers write);
//                       0 = FNV-1a 64 (files written before CRC-32 was adopted; still read).
//                       CRC-32 runs at memory speed (libdeflate, carry-less multiply); FNV-1a's
//                       byte-serial multiply does not (figures:
//                       benchmarks/runtime/results/2026-12-18-figures-from-comments.md).
//   offset 16  uint64   record count
//   offset 24  uint64   payload size in bytes
//   offset 32  uint64   checksum of the payload (see the kind)
//   offset 40  payload
// Readers check the magic, that the version is not newer than they support, the payload size
// (truncation) and the checksum (corruption), and throw InputError naming the file, what was
// found and what is supported. Writers build the payload in memory and write it atomically.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

namespace recon {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "artifact I/O assumes a little-endian host");

constexpr size_t kArtifactHeaderBytes = 40;
enum ArtifactChecksum : uint32_t { kChecksumFnv1a64 = 0, kChecksumCrc32 = 1 };
uint64_t Fnv1a64(const void* data, size_t size);
uint64_t ArtifactChecksumOf(uint32_t kind, const void* data, size_t size);  // kind as above

// Appends fixed-width fields to a payload buffer.
class ArtifactWriter {
 public:
  ArtifactWriter(const char magic[8], uint32_t version) : version_(version) { std::memcpy(magic_, magic, 8); }
  template <class T> void Put(const T& v) {
    static_assert(std::is_trivially_copyable<T>::value, "Put takes fixed-width values");
    const size_t n = buf_.size();
    buf_.resize(n + sizeof(T));
    std::memcpy(buf_.data() + n, &v, sizeof(T));
  }
  void PutBytes(const void* data, size_t size) {
    const size_t n = buf_.size();
    buf_.resize(n + size);
    if (size) std::memcpy(buf_.data() + n, data, size);
  }
  void PutString(const std::string& s) {  // uint32 length + bytes
    Put<uint32_t>(static_cast<uint32_t>(s.size()));
    PutBytes(s.data(), s.size());
  }
  // The 40-byte header (the file is the header, then the payload).
  std::array<uint8_t, kArtifactHeaderBytes> Header(uint64_t record_count) const;
  // Atomic write (temp + rename); returns the SHA-256 of the written file.
  std::string WriteTo(const std::string& path, uint64_t record_count) const;

 private:
  char magic_[8];
  uint32_t version_;
  std::vector<uint8_t> buf_;
};

// Reads and validates an artifact; then Get<T>() walks the payload with bounds checks.
class ArtifactReader {
 public:
  // Throws InputError(path, reason): missing, wrong magic, newer version, truncated, corrupt.
  ArtifactReader(const std::string& path, const char magic[8], uint32_t max_supported_version);
  // Same checks on an in-memory image of the file (path used in messages only).
  ArtifactReader(std::vector<uint8_t> bytes, const std::string& path, const char magic[8],
                 uint32_t max_supported_version);
  uint32_t version() const { return version_; }
  uint64_t record_count() const { return count_; }
  // record_count(), refused (InputError "corrupt") when the rest of the payload cannot hold that
  // many records of at least min_record_bytes each: a damaged count must never size an allocation.
  uint64_t RecordCount(size_t min_record_bytes) const;
  const std::string& path() const { return path_; }
  template <class T> T Get() {
    static_assert(std::is_trivially_copyable<T>::value, "Get takes fixed-width values");
    T v;
    Need(sizeof(T));
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  void GetBytes(void* out, size_t size) {
    Need(size);
    if (size) std::memcpy(out, data_.data() + pos_, size);
    pos_ += size;
  }
  void Skip(size_t size) {
    Need(size);
    pos_ += size;
  }
  std::string GetString();
  bool AtEnd() const { return pos_ == data_.size(); }
  // Throws InputError unless the whole payload was consumed (trailing garbage).
  void ExpectEnd() const;

 private:
  void Validate(const char magic[8], uint32_t max_version);
  void Need(size_t n) const;
  std::vector<uint8_t> data_;
  std::string path_;
  size_t pos_ = kArtifactHeaderBytes;
  uint32_t version_ = 0;
  uint64_t count_ = 0;
};

}  // namespace recon
