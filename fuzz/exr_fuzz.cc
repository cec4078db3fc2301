// libFuzzer target: the depth EXR reader (pipeline/io/exr_depth.h: OpenEXR's core C API fast path,
// libdeflate chunk inflate, the C++ API fallback for tiled files).
#include "fuzz/fuzz_file.h"
#include "pipeline/core/error.h"
#include "pipeline/io/exr_depth.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = recon_fuzz::WriteScratch("depth.exr", data, size);
  try {
    recon::ReadDepthExr(path);
  } catch (const recon::ReconError&) {
  }
  return 0;
}
