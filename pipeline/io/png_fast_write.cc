#include "pipeline/io/png_fast_write.h"

#include <cstring>
#include <stdexcept>

#include "pipeline/io/libdeflate_thread.h"

namespace recon {
namespace {

void PutBe32(uint32_t v, uint8_t* p) {
  p[0] = static_cast<uint8_t>(v >> 24);
  p[1] = static_cast<uint8_t>(v >> 16);
  p[2] = static_cast<uint8_t>(v >> 8);
  p[3] = static_cast<uint8_t>(v);
}

// Appends chunk `type` with `data` (length, type, data, CRC of type + data).
void PutChunk(const char* type, const uint8_t* data, size_t size, std::vector<uint8_t>* out) {
  const size_t at = out->size();
  out->resize(at + 12 + size);
  uint8_t* p = out->data() + at;
  PutBe32(static_cast<uint32_t>(size), p);
  std::memcpy(p + 4, type, 4);
  if (size) std::memcpy(p + 8, data, size);
  PutBe32(static_cast<uint32_t>(libdeflate_crc32(0, p + 4, size + 4)), p + 8 + size);
}

}  // namespace

std::vector<uint8_t> EncodePngFast(const cv::Mat& image, int level) {
  if (image.empty()) throw std::invalid_argument("EncodePngFast: empty image");
  if (image.type() != CV_8UC1 && image.type() != CV_8UC3)
    throw std::invalid_argument("EncodePngFast: only 8-bit grey or BGR images");
  if (level < 0 || level > 12) throw std::invalid_argument("EncodePngFast: level must be in 0..12");
  const int w = image.cols, h = image.rows, ch = image.channels();
  const size_t row_bytes = static_cast<size_t>(w) * ch, stride = row_bytes + 1;
  // Filtered rows: filter byte 2 ("Up"), then each byte minus the one above (as RGB for colour).
  thread_local std::vector<uint8_t> raw, rgb_prev, rgb_cur;
  raw.resize(stride * h);
  rgb_prev.assign(row_bytes, 0);
  rgb_cur.resize(row_bytes);
  for (int y = 0; y < h; ++y) {
    const uint8_t* src = image.ptr<uint8_t>(y);
    if (ch == 3) {
      for (int x = 0; x < w; ++x) {
        rgb_cur[3 * x] = src[3 * x + 2];
        rgb_cur[3 * x + 1] = src[3 * x + 1];
        rgb_cur[3 * x + 2] = src[3 * x];
      }
    } else {
      std::memcpy(rgb_cur.data(), src, row_bytes);
    }
    uint8_t* dst = raw.data() + stride * y;
    dst[0] = 2;
    for (size_t i = 0; i < row_bytes; ++i) dst[1 + i] = static_cast<uint8_t>(rgb_cur[i] - rgb_prev[i]);
    rgb_prev.swap(rgb_cur);
  }
  libdeflate_compressor* c = ThreadCompressor(level);
  thread_local std::vector<uint8_t> z;
  z.resize(libdeflate_zlib_compress_bound(c, raw.size()));
  const size_t zsize = libdeflate_zlib_compress(c, raw.data(), raw.size(), z.data(), z.size());
  if (zsize == 0) throw std::runtime_error("EncodePngFast: deflate failed");
  static const uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<uint8_t> out(kSignature, kSignature + 8);
  out.reserve(8 + 25 + 12 + zsize + 12);
  uint8_t ihdr[13];
  PutBe32(static_cast<uint32_t>(w), ihdr);
  PutBe32(static_cast<uint32_t>(h), ihdr + 4);
  ihdr[8] = 8;                         // bit depth
  ihdr[9] = ch == 3 ? 2 : 0;           // colour type: RGB or grey
  ihdr[10] = ihdr[11] = ihdr[12] = 0;  // deflate, adaptive filtering, no interlace
  PutChunk("IHDR", ihdr, sizeof(ihdr), &out);
  PutChunk("IDAT", z.data(), zsize, &out);
  PutChunk("IEND", nullptr, 0, &out);
  return out;
}

}  // namespace recon
