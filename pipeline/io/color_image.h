// Colour images as the pipeline reads them: extracted frames (10_frames/color/*.png) and the
// recorded sessions' colour files (PNG, JPEG, ...). One reader for both, so every stage gets the
// same pixels: 8-bit RGB / RGBA / grey PNGs go through png_fast_read.h (libdeflate, about 3x
// faster than cv::imread on our frames), everything else through cv::imdecode. Either way the
// result is what cv::imread(path, cv::IMREAD_COLOR) returns.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace recon {

// CV_8UC3, BGR. Throws InputError(path, reason) when the file is missing, unreadable, corrupt or
// not an image.
cv::Mat ReadColorImage(const std::string& path);

}  // namespace recon
