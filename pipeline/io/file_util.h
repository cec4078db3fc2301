// Small file-system helpers shared by every stage: atomic writes, whole-file reads, digests.
//
// Atomic write: data goes to "<path>.tmp.<pid>.<tid>" in the same folder, is flushed and then
// renamed over <path>, so a reader sees either the old complete file or the new complete file,
// never a partial one. Thread safe (distinct paths).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace recon {

// Atomic writes' temporary files, named "<file>.tmp.<pid>.<n>": one that is left over (the writer
// was killed between create and rename) is never a result.
bool IsTempFileName(const std::string& name);
// Removes every such temporary file in dir (and its subfolders when recursive); returns how many.
// Only safe while no other process writes there (the caller holds the session's WorkspaceLock).
size_t RemoveTempFiles(const std::string& dir, bool recursive = true);

// Temp file + rename. Throws OutputError(path, errno text) when it cannot be written (exit 1).
void WriteFileAtomic(const std::string& path, const void* data, size_t size);
void WriteFileAtomic(const std::string& path, const std::string& text);
// The file is head[0..head_size) followed by body[0..body_size) (no concatenated copy).
void WriteFileAtomic(const std::string& path, const void* head, size_t head_size, const void* body, size_t body_size);
// Whole-file reads (one allocation of the file's size). Throw InputError(path, "cannot open ...")
// when missing or unreadable.
std::string ReadFileToString(const std::string& path);
std::vector<uint8_t> ReadFileBytes(const std::string& path);
bool FileExists(const std::string& path);
bool DirExists(const std::string& path);
// Creates the folder and its parents; throws OutputError on failure.
void MakeDirs(const std::string& path);
uint64_t FileSizeBytes(const std::string& path);  // 0 when missing
// Modification time in nanoseconds since the epoch (0 when missing).
int64_t FileMtimeNs(const std::string& path);
// Both from one stat(); false (outputs untouched) when the file is missing or unreadable.
bool StatFile(const std::string& path, uint64_t* size_bytes, int64_t* mtime_ns);
// Joins a and b with one '/', b absolute wins.
std::string JoinPath(const std::string& a, const std::string& b);
std::string ParentDir(const std::string& path);
std::string AbsolutePath(const std::string& path);

// SHA-256 as 64 lowercase hex characters.
std::string Sha256Hex(const void* data, size_t size);
std::string Sha256Hex(const std::string& data);
std::string Sha256File(const std::string& path);  // throws InputError when unreadable

// Incremental SHA-256 (for digests over many pieces, e.g. a config hash over sections), through
// OpenSSL's libcrypto (SHA extensions where the CPU has them: about 2 GB/s here against 0.25 GB/s
// for the portable code it replaced; every artifact write hashes its bytes).
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void Update(const void* data, size_t size);
  void Update(const std::string& s) { Update(s.data(), s.size()); }
  std::string HexDigest();  // finalises; the object must not be updated afterwards

 private:
  void* ctx_;  // EVP_MD_CTX
};

}  // namespace recon
