// One libdeflate decompressor per thread, for the decoders (png_fast_read.cc, exr_fast_read.cc)
// that the peer programs compile too. Null if allocation failed. One compressor per thread and
// level for the encoders (png_fast_write.cc, exr_fast_write.cc).
#pragma once

#include <libdeflate.h>

#include <array>
#include <memory>
#include <new>

namespace recon {

inline libdeflate_decompressor* ThreadDecompressor() {
  struct Free {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
  };
  thread_local std::unique_ptr<libdeflate_decompressor, Free> d(libdeflate_alloc_decompressor());
  return d.get();
}

// level: 0 .. 12 (libdeflate's range). Throws std::bad_alloc when allocation fails.
inline libdeflate_compressor* ThreadCompressor(int level) {
  struct Free {
    void operator()(libdeflate_compressor* c) const { libdeflate_free_compressor(c); }
  };
  thread_local std::array<std::unique_ptr<libdeflate_compressor, Free>, 13> c;
  if (!c[level]) c[level].reset(libdeflate_alloc_compressor(level));
  if (!c[level]) throw std::bad_alloc();
  return c[level].get();
}

}  // namespace recon
