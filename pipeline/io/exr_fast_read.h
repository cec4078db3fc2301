// Fast read of one float32 channel of a scanline OpenEXR file through OpenEXR's core C API
// (openexr.h, OpenEXR >= 3.1), which decodes each chunk straight into the caller's buffer instead
// of going through the C++ library's generic per-pixel conversion (Imf::InputFile: 6.1 ms on our
// 640x480 ZIP depth images). Files whose only channel is that one, ZIP or ZIPS compressed (what
// WriteDepthExr writes), also skip OpenEXR's zlib decompression and its unpack copy: each chunk is
// inflated by libdeflate into a per-thread scratch buffer, and the ZIP predictor and byte
// de-interleave (SSE2) write straight into the image rows (the chunk's storage layout is then the
// image's): 1.5 ms per frame instead of 4.2 ms through OpenEXR's own decompression (one thread,
// io_decode_bench BM_DepthExr). Pixels are the same bit for bit.
// Free of rgbd-recon dependencies on purpose: the peer programs (benchmarks/peers/
// opencv_rgbd_odometry.cc) compile exr_fast_read.cc and read the same frames with the same code,
// so the peer comparison charges both sides the same decoding cost.
// Thread safe (one context per call; no OpenEXR thread pool involved).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace recon {

struct ExrFastReadResult {
  enum Status { kOk, kNotScanline, kError } status = kError;
  std::string message;  // kError: why (OpenEXR's message, or the missing / mistyped channel)
  cv::Mat image;        // kOk: CV_32FC1, the data window's size
};

// Reads channel `channel` (pixel type FLOAT, sampling 1 x 1) of part 0. kNotScanline for tiled or
// deep files (the caller falls back to the C++ API); kError with a message for anything corrupt.
ExrFastReadResult ReadExrFloatChannel(const std::string& path, const char* channel);

}  // namespace recon
