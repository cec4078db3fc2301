#include "pipeline/io/color_image.h"

#include <opencv2/imgcodecs.hpp>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/png_fast_read.h"

namespace recon {

cv::Mat ReadColorImage(const std::string& path) {
  if (!FileExists(path)) throw InputError(path, "missing colour image");
  const std::string bytes = ReadFileToString(path);
  const uint8_t* data = reinterpret_cast<const uint8_t*>(bytes.data());
  PngFastReadResult png = DecodePngFast(data, bytes.size());
  if (png.status == PngFastReadResult::kOk) return png.image;
  if (png.status == PngFastReadResult::kError) throw InputError(path, "cannot decode colour image: " + png.message);
  const cv::Mat img = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<uint8_t*>(data)),
                                   cv::IMREAD_COLOR);
  if (img.empty()) throw InputError(path, "cannot decode colour image (corrupt or not an image)");
  return img;
}

}  // namespace recon
