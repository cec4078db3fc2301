// PNG encoding of 8-bit images with libdeflate, for pictures written often (the correspondence
// stage's match pictures): every row filtered "Up" (the byte minus the byte above; 0 above the
// first row) and the whole image deflated in one call into one IDAT chunk. On a 1280x480 match
// picture: 18 vs 44 ms for cv::imencode at zlib level 1, files 18 % larger (io_decode_bench
// BM_PngWrite*, medians of 3). Any PNG reader decodes the exact pixels (tests/unit/io_color_image_test.cc
// checks cv::imdecode and png_fast_read.h).
// Input: CV_8UC1 (grey) or CV_8UC3 (BGR, OpenCV's order; stored as RGB). Thread safe (one
// libdeflate compressor per thread and level).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace recon {

// level: libdeflate compression level 0 (stored: no compression, the fastest to write and read),
// 1 (the fastest that compresses) .. 12. Throws std::invalid_argument for another
// image type or an empty image.
std::vector<uint8_t> EncodePngFast(const cv::Mat& image, int level = 1);

}  // namespace recon
