// libFuzzer target: the PNG colour and 16-bit depth decoders (pipeline/io/png_fast_read.h).
#include <cstddef>
#include <cstdint>

#include "pipeline/io/png_fast_read.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // A small pixel limit keeps each execution fast; the size checks are what is under test.
  recon::DecodePngFast(data, size, uint64_t(1) << 22);
  recon::DecodePngFast16(data, size, uint64_t(1) << 22);
  return 0;
}
