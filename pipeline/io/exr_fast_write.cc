#include "pipeline/io/exr_fast_write.h"

#include <algorithm>
#include <cstring>
#include <map>
#include <stdexcept>

#include "pipeline/io/libdeflate_thread.h"

namespace recon {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "EXR is little-endian: the rows are written as they are");

constexpr int kRowsPerZipChunk = 16;    // OpenEXR's ZIP_COMPRESSION (ZIPS is 1)
constexpr uint8_t kZipCompression = 3;  // Imf::ZIP_COMPRESSION
constexpr int32_t kFloatPixels = 2;     // Imf::FLOAT

template <class T> void Put(std::vector<uint8_t>* out, T v) {
  const size_t at = out->size();
  out->resize(at + sizeof(T));
  std::memcpy(out->data() + at, &v, sizeof(T));
}

void PutAttribute(std::vector<uint8_t>* out, const std::string& name, const char* type, const std::vector<uint8_t>& v) {
  out->insert(out->end(), name.begin(), name.end());
  out->push_back(0);
  out->insert(out->end(), type, type + std::strlen(type) + 1);
  Put<int32_t>(out, static_cast<int32_t>(v.size()));
  out->insert(out->end(), v.begin(), v.end());
}

template <class... T> std::vector<uint8_t> Bytes(T... v) {
  std::vector<uint8_t> b;
  (Put(&b, v), ...);
  return b;
}

// OpenEXR's ZIP chunk transform: the even bytes, then the odd ones; then each byte replaced by its
// difference to the previous one plus 128 (the first kept). `raw` -> `out`, n bytes.
void SplitAndPredict(const uint8_t* raw, size_t n, uint8_t* split, uint8_t* out) {
  const size_t half = (n + 1) / 2;
  for (size_t k = 0; k < n / 2; ++k) {
    split[k] = raw[2 * k];
    split[half + k] = raw[2 * k + 1];
  }
  if (n % 2) split[half - 1] = raw[n - 1];
  if (n == 0) return;
  out[0] = split[0];
  for (size_t i = 1; i < n; ++i) out[i] = static_cast<uint8_t>(split[i] - split[i - 1] + 128);
}

}  // namespace

std::vector<uint8_t> EncodeExrFloatChannel(const cv::Mat& image, const std::string& channel,
                                           const std::vector<std::pair<std::string, std::string>>& string_attributes,
                                           int level) {
  if (image.empty() || image.type() != CV_32FC1)
    throw std::invalid_argument("EncodeExrFloatChannel: needs a non-empty CV_32FC1 image");
  if (level < 0 || level > 12) throw std::invalid_argument("EncodeExrFloatChannel: level must be in 0..12");
  if (channel.empty()) throw std::invalid_argument("EncodeExrFloatChannel: empty channel name");
  const int w = image.cols, h = image.rows;
  std::vector<uint8_t> out = Bytes<uint32_t, uint32_t>(20000630, 2);  // magic; version 2, single-part scanline
  std::vector<uint8_t> chlist(channel.begin(), channel.end());
  chlist.push_back(0);
  for (uint8_t b : Bytes<int32_t, uint32_t, int32_t, int32_t>(kFloatPixels, 0, 1, 1)) chlist.push_back(b);
  chlist.push_back(0);  // pixel type, pLinear + 3 reserved bytes, x / y sampling; list end
  std::map<std::string, std::pair<const char*, std::vector<uint8_t>>> attrs = {
      {"channels", {"chlist", chlist}},
      {"compression", {"compression", {kZipCompression}}},
      {"dataWindow", {"box2i", Bytes<int32_t, int32_t, int32_t, int32_t>(0, 0, w - 1, h - 1)}},
      {"displayWindow", {"box2i", Bytes<int32_t, int32_t, int32_t, int32_t>(0, 0, w - 1, h - 1)}},
      {"lineOrder", {"lineOrder", {0}}},  // increasing y
      {"pixelAspectRatio", {"float", Bytes<float>(1.0f)}},
      {"screenWindowCenter", {"v2f", Bytes<float, float>(0.0f, 0.0f)}},
      {"screenWindowWidth", {"float", Bytes<float>(1.0f)}},
  };
  for (const auto& [name, value] : string_attributes)
    attrs[name] = {"string", std::vector<uint8_t>(value.begin(), value.end())};
  for (const auto& [name, typed] : attrs) PutAttribute(&out, name, typed.first, typed.second);
  out.push_back(0);  // header end
  const int chunks = (h + kRowsPerZipChunk - 1) / kRowsPerZipChunk;
  const size_t table = out.size();
  out.resize(table + sizeof(uint64_t) * chunks);
  // Level 0: every chunk stored raw, as OpenEXR stores a chunk that would not shrink.
  libdeflate_compressor* c = level > 0 ? ThreadCompressor(level) : nullptr;
  const size_t max_raw = size_t{4} * w * kRowsPerZipChunk;
  thread_local std::vector<uint8_t> raw, split, predicted, z;
  raw.resize(max_raw);
  split.resize(max_raw);
  predicted.resize(max_raw);
  if (c) z.resize(libdeflate_zlib_compress_bound(c, max_raw));
  out.reserve(out.size() + h * size_t{4} * w / (c ? 2 : 1) + chunks * size_t{8});
  for (int k = 0; k < chunks; ++k) {
    const int y0 = k * kRowsPerZipChunk, rows = std::min(kRowsPerZipChunk, h - y0);
    const size_t n = size_t{4} * w * rows;
    for (int r = 0; r < rows; ++r) std::memcpy(raw.data() + size_t{4} * w * r, image.ptr<float>(y0 + r), size_t{4} * w);
    size_t zsize = 0;
    if (c) {
      SplitAndPredict(raw.data(), n, split.data(), predicted.data());
      zsize = libdeflate_zlib_compress(c, predicted.data(), n, z.data(), z.size());
    }
    const bool packed = zsize > 0 && zsize < n;  // else stored raw (a reader tells by the size)
    const uint64_t at = out.size();
    std::memcpy(out.data() + table + sizeof(uint64_t) * k, &at, sizeof(at));
    Put<int32_t>(&out, y0);
    Put<int32_t>(&out, static_cast<int32_t>(packed ? zsize : n));
    const uint8_t* data = packed ? z.data() : raw.data();
    out.insert(out.end(), data, data + (packed ? zsize : n));
  }
  return out;
}

}  // namespace recon
