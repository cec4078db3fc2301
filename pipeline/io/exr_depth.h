// Depth images as single-channel float32 OpenEXR files, metres, 0 = invalid. The channel is "Y":
// OpenCV (cv::imread with OPENCV_IO_ENABLE_OPENEXR), imageio and OpenEXR's RGBA interface read a
// lone "Y" as the grey value, i.e. metres, where a lone "Z" reads as all zeros without an error
// (figures: benchmarks/runtime/results/2026-12-18-exr-readers.md). Header attributes "units" ("m")
// and "frame" say what the values are. Written by exr_fast_write.h (OpenEXR's file layout and ZIP
// compression, deflated by libdeflate; lossless: the round trip is bit-exact). Read through OpenEXR's core C API
// (exr_fast_read.h; tiled files through the C++ API). Only exr_depth.cc and exr_fast_read.h include OpenEXR headers.
// Thread safe: OpenEXR's own thread pool is disabled so OpenMP loops stay deterministic.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace recon {

// libdeflate's fastest level: the depth write was most of extract_frames' CPU, and the files are only
// slightly larger than at higher levels (figures: benchmarks/runtime/results/2026-12-18-rpy-rate.md).
inline constexpr int kDepthExrDeflateLevel = 1;
// depth_m: CV_32FC1. Encoded in memory (deflate_level 0..12: exr_fast_write.h; 0 = chunks stored raw),
// then written atomically (temp + rename); returns the SHA-256 (hex) of the bytes written. Throws
// OutputError (path, errno text) on failure.
std::string WriteDepthExr(const std::string& path, const cv::Mat& depth_m, int deflate_level = kDepthExrDeflateLevel);
// Returns CV_32FC1 metres from the first float32 channel of kDepthExrChannels the file has (so
// files of older versions, "Z", and float EXRs written by OpenCV, "Y" or "B G R", read too).
// Throws InputError(path, reason) when missing, not EXR, or without such a channel.
cv::Mat ReadDepthExr(const std::string& path);
// The depth channels read, in this order of preference; the first is the one written.
inline const std::vector<std::string> kDepthExrChannels = {"Y", "Z", "depth", "R"};

}  // namespace recon
