#include "pipeline/io/color_image.h"

#include <jpeglib.h>

#include <algorithm>
#include <csetjmp>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/png_fast_read.h"

namespace recon {
namespace {

// libjpeg reports through callbacks; longjmp back out on errors and on warnings alike (a warning
// is how libjpeg says "premature end of data" or "corrupt data", then fills in grey).
struct JpegErrorManager {
  jpeg_error_mgr pub;
  jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};
void JpegErrorExit(j_common_ptr cinfo) {
  JpegErrorManager* m = reinterpret_cast<JpegErrorManager*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, m->message);
  std::longjmp(m->jump, 1);
}
void JpegEmitMessage(j_common_ptr cinfo, int msg_level) {
  if (msg_level < 0) JpegErrorExit(cinfo);  // -1: a warning; >= 0: trace messages, ignored
}

bool IsJpeg(const std::vector<uint8_t>& b) { return b.size() >= 3 && b[0] == 0xff && b[1] == 0xd8 && b[2] == 0xff; }

// Width x height a PNG (IHDR) or JPEG (first SOF marker) header announces; 0 when there is none to
// read here (the decoders then say what is wrong).
uint64_t HeaderPixels(const std::vector<uint8_t>& b) {
  auto be16 = [&](size_t i) { return uint64_t(b[i]) << 8 | b[i + 1]; };
  auto be32 = [&](size_t i) { return be16(i) << 16 | be16(i + 2); };
  static const uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() >= 24 && std::equal(kPng, kPng + 8, b.begin()) && std::equal(b.begin() + 12, b.begin() + 16, "IHDR"))
    return be32(16) * be32(20);
  if (!IsJpeg(b)) return 0;
  for (size_t i = 2; i + 9 < b.size() && b[i] == 0xff;) {
    const uint8_t m = b[i + 1];
    if (m == 0xff) {  // fill byte
      ++i;
      continue;
    }
    if (m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc) return be16(i + 5) * be16(i + 7);
    i += 2 + be16(i + 2);
  }
  return 0;
}

// The decoded image (bytes_per_pixel) beside the file's bytes, against the memory budget, before decoding.
void RequireDecodeMemory(const std::vector<uint8_t>& bytes, int bytes_per_pixel, const std::string& path) {
  const uint64_t px = std::min(HeaderPixels(bytes), kMaxImagePixels);  // more is refused by the decoders
  RequireMemory(bytes.size() + px * bytes_per_pixel, "decoding " + path + " (" + std::to_string(px) + " pixels x " +
                                                         std::to_string(bytes_per_pixel) + " bytes + the file)");
}

std::vector<uint8_t> ReadImageBytes(const std::string& path, const char* what) {
  if (DirExists(path)) throw InputError(path, std::string("is a folder, not a ") + what);
  if (!FileExists(path)) throw InputError(path, std::string("missing ") + what);
  std::vector<uint8_t> bytes = ReadFileBytes(path);
  if (bytes.empty()) throw InputError(path, std::string("empty ") + what + " file");
  return bytes;
}

void CheckDecodedSize(const cv::Mat& img, uint64_t max_pixels, const std::string& path) {
  if (uint64_t(img.rows) * uint64_t(img.cols) > max_pixels)
    throw InputError(path, "image of " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
                               " pixels is larger than the limit of " + std::to_string(max_pixels));
}

}  // namespace

std::string CheckJpegStream(const uint8_t* data, size_t size, uint64_t max_pixels) {
  jpeg_decompress_struct cinfo;
  JpegErrorManager err;
  cinfo.err = jpeg_std_error(&err.pub);
  err.pub.error_exit = JpegErrorExit;
  err.pub.emit_message = JpegEmitMessage;
  err.message[0] = '\0';
  std::vector<uint8_t> row;  // not touched between setjmp and a longjmp that returns here
  if (setjmp(err.jump)) {
    jpeg_destroy_decompress(&cinfo);
    return std::string("corrupt or truncated JPEG (") + err.message + ")";
  }
  jpeg_create_decompress(&cinfo);
  jpeg_mem_src(&cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(&cinfo, TRUE);
  if (uint64_t(cinfo.image_width) * cinfo.image_height > max_pixels) {
    const std::string why = "JPEG header claims " + std::to_string(cinfo.image_width) + "x" +
                            std::to_string(cinfo.image_height) + " pixels, more than the limit of " +
                            std::to_string(max_pixels);
    jpeg_destroy_decompress(&cinfo);
    return why;
  }
  // The cheapest output that still runs the entropy decoder over every scan (where truncation
  // and corruption show): grey, at 1/8 scale.
  cinfo.out_color_space = JCS_GRAYSCALE;
  cinfo.scale_num = 1;
  cinfo.scale_denom = 8;
  cinfo.dct_method = JDCT_IFAST;
  jpeg_start_decompress(&cinfo);
  row.resize(size_t(cinfo.output_width) * cinfo.output_components);
  JSAMPROW rows[1] = {row.data()};
  while (cinfo.output_scanline < cinfo.output_height) jpeg_read_scanlines(&cinfo, rows, 1);
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  return "";
}

cv::Mat ReadColorImage(const std::string& path, uint64_t max_pixels) {
  const std::vector<uint8_t> bytes = ReadImageBytes(path, "colour image");
  RequireDecodeMemory(bytes, 3, path);  // CV_8UC3
  PngFastReadResult png = DecodePngFast(bytes.data(), bytes.size(), max_pixels);
  if (png.status == PngFastReadResult::kOk) return png.image;
  if (png.status == PngFastReadResult::kError) throw InputError(path, "cannot decode colour image: " + png.message);
  if (IsJpeg(bytes)) {
    const std::string why = CheckJpegStream(bytes.data(), bytes.size(), max_pixels);
    if (!why.empty()) throw InputError(path, "cannot decode colour image: " + why);
  }
  const cv::Mat img = cv::imdecode(bytes, cv::IMREAD_COLOR);
  if (img.empty()) throw InputError(path, "cannot decode colour image (corrupt or not an image)");
  CheckDecodedSize(img, max_pixels, path);
  return img;
}

cv::Mat ReadDepthPng16(const std::string& path, uint64_t max_pixels) {
  const std::vector<uint8_t> bytes = ReadImageBytes(path, "depth image");
  RequireDecodeMemory(bytes, 2, path);  // CV_16UC1
  PngFastReadResult png = DecodePngFast16(bytes.data(), bytes.size(), max_pixels);
  if (png.status == PngFastReadResult::kOk) return png.image;
  if (png.status == PngFastReadResult::kError) throw InputError(path, "cannot decode depth image: " + png.message);
  const cv::Mat raw = cv::imdecode(bytes, cv::IMREAD_ANYDEPTH);
  if (raw.empty()) throw InputError(path, "cannot decode depth image (corrupt or not an image)");
  CheckDecodedSize(raw, max_pixels, path);
  return raw;
}

}  // namespace recon
