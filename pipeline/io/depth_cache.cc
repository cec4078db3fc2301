#include "pipeline/io/depth_cache.h"

#include <map>
#include <mutex>

#include "pipeline/core/memory_budget.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

struct Entry {
  uint64_t size = 0;
  int64_t mtime_ns = 0;
  cv::Mat depth;
};

struct Cache {
  std::mutex mutex;
  size_t budget = 0, bytes = 0;
  std::map<std::string, Entry> entries;
};

Cache& TheCache() {
  static Cache c;
  return c;
}

size_t Bytes(const cv::Mat& m) { return m.total() * m.elemSize(); }

}  // namespace

void SetDepthCacheBudget(size_t bytes) {
  Cache& c = TheCache();
  std::lock_guard<std::mutex> lock(c.mutex);
  c.entries.clear();
  c.bytes = 0;
  c.budget = bytes;
  // What the cache holds counts against the memory budget (core/memory_budget.h).
  SetHeldMemoryProbe(bytes > 0 ? +[]() -> uint64_t { return DepthCacheBytes(); } : nullptr,
                     "the depth cache (job.depth_cache_mb)");
}

size_t DepthCacheBytes() {
  Cache& c = TheCache();
  std::lock_guard<std::mutex> lock(c.mutex);
  return c.bytes;
}

void ForgetCachedDepth(const std::string& path) {
  Cache& c = TheCache();
  std::lock_guard<std::mutex> lock(c.mutex);
  auto it = c.entries.find(path);
  if (it == c.entries.end()) return;
  c.bytes -= Bytes(it->second.depth);
  c.entries.erase(it);
}

cv::Mat ReadDepthExrCached(const std::string& path) {
  Cache& c = TheCache();
  uint64_t size = 0;
  int64_t mtime_ns = 0;
  bool off;
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    off = c.budget == 0;
  }
  if (off) return ReadDepthExr(path);  // not under the lock: decoding may ask the budget, whose probe locks
  const bool have_stat = StatFile(path, &size, &mtime_ns);
  if (have_stat) {
    std::lock_guard<std::mutex> lock(c.mutex);
    auto it = c.entries.find(path);
    if (it != c.entries.end()) {
      if (it->second.size == size && it->second.mtime_ns == mtime_ns) return it->second.depth;  // shared: read-only
      c.bytes -= Bytes(it->second.depth);  // the file changed: decode again
      c.entries.erase(it);
    }
  }
  cv::Mat depth = ReadDepthExr(path);  // throws for a missing or corrupt file
  if (have_stat) {
    std::lock_guard<std::mutex> lock(c.mutex);
    if (c.bytes + Bytes(depth) <= c.budget && !c.entries.count(path)) {
      c.entries[path] = Entry{size, mtime_ns, depth};  // shared with the caller
      c.bytes += Bytes(depth);
    }
  }
  return depth;
}

}  // namespace recon
