// Depth images as single-channel float32 OpenEXR files (channel "Z"), metres, 0 = invalid.
// Written with the OpenEXR API (OpenCV 4.6 disables its EXR codec by default), ZIP compression
// (lossless: the round trip is bit-exact). Read through OpenEXR's core C API (exr_fast_read.h;
// tiled files through the C++ API). Only exr_depth.cc and exr_fast_read.h include OpenEXR headers.
// Thread safe: OpenEXR's own thread pool is disabled so OpenMP loops stay deterministic.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace recon {

// depth_m: CV_32FC1. Atomic write (temp + rename). Throws OutputError (path, errno text) on failure.
void WriteDepthExr(const std::string& path, const cv::Mat& depth_m);
// Returns CV_32FC1 metres. Throws InputError(path, reason) when missing, not EXR, or without a
// single float channel.
cv::Mat ReadDepthExr(const std::string& path);

}  // namespace recon
