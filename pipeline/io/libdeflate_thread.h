// One libdeflate decompressor per thread, for the decoders (png_fast_read.cc, exr_fast_read.cc)
// that the peer programs compile too. Null if allocation failed.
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
