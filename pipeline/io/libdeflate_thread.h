// One libdeflate decompressor per thread, for the header-only decoders (png_fast_read.h,
// exr_fast_read.h) that the peer programs include too. Null if allocation failed.
#pragma once

#include <libdeflate.h>

#include <memory>

namespace recon {

inline libdeflate_decompressor* ThreadDecompressor() {
  struct Free {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
  };
  thread_local std::unique_ptr<libdeflate_decompressor, Free> d(libdeflate_alloc_decompressor());
  return d.get();
}

}  // namespace recon
