// Fast read of one float32 channel of a scanline OpenEXR file through OpenEXR's core C API
// (openexr.h, OpenEXR >= 3.1), which decodes each chunk straight into the caller's buffer instead
// of going through the C++ library's generic per-pixel conversion (Imf::InputFile). Files whose
// only channel is that one, ZIP or ZIPS compressed (what WriteDepthExr writes), also skip OpenEXR's
// zlib decompression and its unpack copy: each chunk is inflated by libdeflate into a per-thread
// scratch buffer, and the ZIP predictor and byte de-interleave (SSE2) write straight into the image
// rows (the chunk's storage layout is then the image's). Pixels are the same bit for bit
// (io_decode_bench BM_DepthExr; figures: benchmarks/runtime/results/2026-12-18-figures-from-comments.md).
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
  std::string channel;  // kOk: the channel read
};

// Reads channel `channel` (pixel type FLOAT, sampling 1 x 1) of part 0. kNotScanline for tiled or
// deep files (the caller falls back to the C++ API); kError with a message for anything corrupt.
ExrFastReadResult ReadExrFloatChannel(const std::string& path, const char* channel);
// The same for the first of `channels` (in this order of preference) that the file has; kError
// naming them all when it has none. result.channel names the one read.
ExrFastReadResult ReadExrFloatChannel(const std::string& path, const std::vector<std::string>& channels);

}  // namespace recon
