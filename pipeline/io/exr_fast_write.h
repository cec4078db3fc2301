// Encoding of one float32 channel as a scanline OpenEXR file with ZIP compression, without the
// OpenEXR library: the counterpart of exr_fast_read.h for WriteDepthExr (io/exr_depth.h). The
// header is the one OpenEXR 3.1 writes for such an image (the required attributes and the given
// string attributes, in name order, as Imf::Header stores them); each chunk of 16 rows is byte-split
// and delta-coded as OpenEXR's ZIP compressor does and deflated by libdeflate in zlib format, so any
// EXR reader decodes the same bits. Only the deflate streams differ from OpenEXR's (libdeflate, not
// zlib), which costs a fraction of the CPU (figures: benchmarks/runtime/results/2026-12-18-rpy-rate.md).
// A chunk that would not shrink is stored raw, as OpenEXR does. Thread safe (one compressor per
// thread and level, io/libdeflate_thread.h).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace recon {

// image: CV_32FC1 (any stride). channel: the channel's name (e.g. "Y"). string_attributes: extra
// header attributes of type "string" (name, value). level: libdeflate level 1..12, or 0 for
// every chunk stored raw (no deflate: ~5x the bytes, the fastest to write and read). Returns the
// file's bytes. Throws std::invalid_argument for another image type, an empty image or a bad level.
std::vector<uint8_t> EncodeExrFloatChannel(const cv::Mat& image, const std::string& channel,
                                           const std::vector<std::pair<std::string, std::string>>& string_attributes,
                                           int level);

}  // namespace recon
