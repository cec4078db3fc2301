#include "pipeline/io/file_util.h"

#include <openssl/evp.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "pipeline/core/error.h"

namespace recon {
namespace fs = std::filesystem;

void WriteFileAtomic(const std::string& path, const void* head, size_t head_size, const void* body, size_t body_size) {
  static std::atomic<uint64_t> counter{0};
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw OutputError(path, std::string("cannot create temporary file: ") + std::strerror(errno));
  const size_t written =
      (head_size ? std::fwrite(head, 1, head_size, f) : 0) + (body_size ? std::fwrite(body, 1, body_size, f) : 0);
  int err = written == head_size + body_size ? 0 : errno;
  if (std::fflush(f) != 0 && err == 0) err = errno;
  if (std::fclose(f) != 0 && err == 0) err = errno;
  if (err != 0 || written != head_size + body_size) {
    std::remove(tmp.c_str());
    throw OutputError(path, std::string("write failed: ") + std::strerror(err != 0 ? err : EIO));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    std::remove(tmp.c_str());
    throw OutputError(path, std::string("cannot rename temporary file into place: ") + std::strerror(e));
  }
}

void WriteFileAtomic(const std::string& path, const void* data, size_t size) {
  WriteFileAtomic(path, data, size, nullptr, 0);
}

void WriteFileAtomic(const std::string& path, const std::string& text) {
  WriteFileAtomic(path, text.data(), text.size());
}

namespace {
// Reads the whole file into *out (resized to fit), in one read of its size when it is regular.
template <class Buffer> void ReadWholeFile(const std::string& path, Buffer* out) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path, std::string("cannot open: ") + (errno == ENOENT ? "missing" : std::strerror(errno)));
  struct stat st;
  const size_t expect = ::fstat(::fileno(f), &st) == 0 && st.st_size > 0 ? static_cast<size_t>(st.st_size) : 0;
  out->resize(expect);
  size_t have = expect ? std::fread(&(*out)[0], 1, expect, f) : 0;
  out->resize(have);
  char more[65536];  // a file that grew, or one whose size stat does not tell
  for (size_t got; (got = std::fread(more, 1, sizeof(more), f)) > 0; have += got)
    out->insert(out->end(), more, more + got);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw InputError(path, "read error");
}
}  // namespace

std::string ReadFileToString(const std::string& path) {
  std::string s;
  ReadWholeFile(path, &s);
  return s;
}

std::vector<uint8_t> ReadFileBytes(const std::string& path) {
  std::vector<uint8_t> v;
  ReadWholeFile(path, &v);
  return v;
}

bool IsTempFileName(const std::string& name) {
  // <file>.tmp.<digits>.<digits>
  const size_t tmp = name.rfind(".tmp.");
  if (tmp == std::string::npos || tmp == 0) return false;
  const std::string rest = name.substr(tmp + 5);
  const size_t dot = rest.find('.');
  if (dot == std::string::npos || dot == 0 || dot + 1 == rest.size()) return false;
  for (size_t i = 0; i < rest.size(); ++i)
    if (i != dot && !std::isdigit(static_cast<unsigned char>(rest[i]))) return false;
  return true;
}

size_t RemoveTempFiles(const std::string& dir, bool recursive) {
  size_t removed = 0;
  if (!DirExists(dir)) return 0;
  auto consider = [&](const fs::directory_entry& e) {
    std::error_code ec;
    if (e.is_regular_file(ec) && IsTempFileName(e.path().filename().string()) && fs::remove(e.path(), ec)) ++removed;
  };
  std::error_code ec;
  if (recursive) {
    for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) consider(*it);
  } else {
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) consider(*it);
  }
  return removed;
}

bool FileExists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}
bool DirExists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}
void MakeDirs(const std::string& path) {
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec && !DirExists(path)) throw OutputError(path, "cannot create folder: " + ec.message());
}
bool StatFile(const std::string& path, uint64_t* size_bytes, int64_t* mtime_ns) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return false;
  *size_bytes = static_cast<uint64_t>(st.st_size);
  *mtime_ns = static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec;
  return true;
}
uint64_t FileSizeBytes(const std::string& path) {
  uint64_t size = 0;
  int64_t mtime = 0;
  return StatFile(path, &size, &mtime) ? size : 0;
}
int64_t FileMtimeNs(const std::string& path) {
  uint64_t size = 0;
  int64_t mtime = 0;
  return StatFile(path, &size, &mtime) ? mtime : 0;
}
std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty() || (!b.empty() && b[0] == '/')) return b;
  if (b.empty()) return a;
  return a.back() == '/' ? a + b : a + "/" + b;
}
std::string ParentDir(const std::string& path) {
  const fs::path p = fs::path(path).parent_path();
  return p.empty() ? "." : p.string();
}
std::string AbsolutePath(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::absolute(path, ec);
  return ec ? path : p.lexically_normal().string();
}

// ---- SHA-256 ----
Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  EVP_MD_CTX* c = static_cast<EVP_MD_CTX*>(ctx_);
  RECON_CHECK(c != nullptr && EVP_DigestInit_ex(c, EVP_sha256(), nullptr) == 1);
}

Sha256::~Sha256() { EVP_MD_CTX_free(static_cast<EVP_MD_CTX*>(ctx_)); }

void Sha256::Update(const void* data, size_t size) {
  if (size) RECON_CHECK(EVP_DigestUpdate(static_cast<EVP_MD_CTX*>(ctx_), data, size) == 1);
}

std::string Sha256::HexDigest() {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  RECON_CHECK(EVP_DigestFinal_ex(static_cast<EVP_MD_CTX*>(ctx_), md, &n) == 1 && n == 32);
  static const char* hex = "0123456789abcdef";
  std::string out(64, '0');
  for (unsigned int i = 0; i < n; ++i) {
    out[2 * i] = hex[md[i] >> 4];
    out[2 * i + 1] = hex[md[i] & 15];
  }
  return out;
}

std::string Sha256Hex(const void* data, size_t size) {
  Sha256 s;
  s.Update(data, size);
  return s.HexDigest();
}
std::string Sha256Hex(const std::string& data) { return Sha256Hex(data.data(), data.size()); }
std::string Sha256File(const std::string& path) { return Sha256Hex(ReadFileToString(path)); }

}  // namespace recon
