// Fast decoding of the PNG files the pipeline writes and reads most (8-bit RGB, RGBA or grey,
// non-interlaced): the zlib stream is inflated in one call by libdeflate and the rows are
// unfiltered here, in about a third of cv::imdecode's time on the frames extract_frames writes
// (build/bench/io_decode_bench; figures: benchmarks/runtime/results/2026-12-18-figures-from-comments.md).
// The pixels are those cv::imdecode(..., cv::IMREAD_COLOR) gives, bit for bit (BGR order; alpha
// dropped; grey replicated to three channels; gamma and colour-profile chunks ignored, as OpenCV
// ignores them); the tests compare the two on every filter type and colour type.
// Free of rgbd-recon dependencies on purpose, as exr_fast_read.h: the peer programs
// (benchmarks/peers) compile png_fast_read.cc and read frames with the same code.
// Thread safe (one libdeflate decompressor and one set of scratch buffers per thread).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace recon {

struct PngFastReadResult {
  // kUnsupported: not a PNG, or a kind this reader leaves to cv::imdecode (bit depth other than 8,
  // palette, grey + alpha, interlaced); the caller falls back. kError: a PNG that is corrupt
  // (truncated, bad CRC, bad zlib stream, bad filter byte); `message` says what.
  enum Status { kOk, kUnsupported, kError } status = kError;
  std::string message;
  cv::Mat image;  // kOk: CV_8UC3, BGR
};

namespace png_fast_read_detail {

inline uint32_t Be32(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | uint32_t(p[3]);
}

// The Paeth predictor (ties: a, then b), written without branches: the choice is data dependent
// and mispredicted branches made it the decoder's largest cost.
inline uint8_t Paeth(int a, int b, int c) {
  const int pa = std::abs(b - c), pb = std::abs(a - c), pc = std::abs(a + b - 2 * c);  // |p - a|, |p - b|, |p - c|
  const int bc = pb <= pc ? b : c;
  return static_cast<uint8_t>(((pa <= pb) & (pa <= pc)) ? a : bc);
}

}  // namespace png_fast_read_detail

// Decodes the PNG file held in data[0..size). A header claiming more than max_pixels pixels, or
// more than the compressed data can hold, is kError before anything of that size is allocated.
PngFastReadResult DecodePngFast(const uint8_t* data, size_t size, uint64_t max_pixels = uint64_t(1) << 26);
// The same for 16-bit grey PNGs (depth images): kOk gives CV_16UC1 in host byte order; other
// kinds are kUnsupported.
PngFastReadResult DecodePngFast16(const uint8_t* data, size_t size, uint64_t max_pixels = uint64_t(1) << 26);

}  // namespace recon
