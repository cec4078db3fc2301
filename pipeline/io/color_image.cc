#include "pipeline/io/color_image.h"

#include <opencv2/imgcodecs.hpp>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/png_fast_read.h"

namespace recon {

cv::Mat ReadColorImage(const std::string& path) {
  if (!FileExists(path)) throw InputError(path, "missing colour image");
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  if (bytes.empty()) throw InputError(path, "empty colour image file");
  PngFastReadResult png = DecodePngFast(bytes.data(), bytes.size());
  if (png.status == PngFastReadResult::kOk) return png.image;
  if (png.status == PngFastReadResult::kError) throw InputError(path, "cannot decode colour image: " + png.message);
  const cv::Mat img = cv::imdecode(bytes, cv::IMREAD_COLOR);
  if (img.empty()) throw InputError(path, "cannot decode colour image (corrupt or not an image)");
  return img;
}

}  // namespace recon
