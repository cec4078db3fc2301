// Colour images as the pipeline reads them: extracted frames (10_frames/color/*.png) and the
// recorded sessions' colour files (PNG, JPEG, ...). One reader for both, so every stage gets the
// same pixels: 8-bit RGB / RGBA / grey PNGs go through png_fast_read.h (libdeflate, about 3x
// faster than cv::imread on our frames), everything else through cv::imdecode. Either way the
// result is what cv::imread(path, cv::IMREAD_COLOR) returns.
//
// Nothing wrong passes as right: cv::imdecode returns a non-empty image for a truncated JPEG (the
// missing rows grey) and lets libjpeg/libpng print warnings to stderr. So a JPEG is first decoded
// whole by libjpeg with every warning an error (a short or corrupt stream is an InputError naming
// the file), and every image's size is checked against kMaxImagePixels before any allocation.
#pragma once

#include <opencv2/core.hpp>
#include <cstdint>
#include <string>

namespace recon {

// Largest image any reader accepts, in pixels (a header claiming more is corrupt or hostile:
// 60000 x 60000 would need 10 GB before the decoder notices the data is missing).
constexpr uint64_t kMaxImagePixels = uint64_t(1) << 26;  // 67 Mpx: 8192 x 8192

// CV_8UC3, BGR. Throws InputError(path, reason) when the file is missing, unreadable, corrupt,
// truncated, larger than max_pixels or not an image.
cv::Mat ReadColorImage(const std::string& path, uint64_t max_pixels = kMaxImagePixels);

// 16-bit single-channel PNG (TUM / 7-Scenes / Open3D depth) as CV_16UC1, raw units. Same checks
// as ReadColorImage; other kinds of PNG go through cv::imread(IMREAD_ANYDEPTH).
cv::Mat ReadDepthPng16(const std::string& path, uint64_t max_pixels = kMaxImagePixels);

// Decodes a JPEG stream completely with libjpeg, warnings as errors, without keeping the pixels;
// returns "" when it is whole and sound, else why not. Width and height are checked against
// max_pixels from the header, before any decoding.
std::string CheckJpegStream(const uint8_t* data, size_t size, uint64_t max_pixels = kMaxImagePixels);

}  // namespace recon
