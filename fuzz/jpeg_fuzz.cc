// libFuzzer target: the JPEG stream check (pipeline/io/color_image.h CheckJpegStream), libjpeg
// with warnings as errors.
#include <cstddef>
#include <cstdint>

#include "pipeline/io/color_image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  recon::CheckJpegStream(data, size, uint64_t(1) << 22);
  return 0;
}
