#include "pipeline/io/png_fast_read.h"

#include <libdeflate.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "pipeline/io/libdeflate_thread.h"

namespace recon {

namespace png_fast_read_detail {

#if defined(__SSE2__)
// One pixel of kBpp (3 or 4) bytes as 16-bit lanes. Loads and stores move 4 bytes: the callers
// keep 16 bytes of slack after their buffers, and a 3-byte pixel's fourth lane is never used
// (lanes are independent in every operation below).
inline __m128i LoadPixel(const uint8_t* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return _mm_unpacklo_epi8(_mm_cvtsi32_si128(static_cast<int>(v)), _mm_setzero_si128());
}
inline void StorePixel(uint8_t* p, __m128i v) {
  const uint32_t x = static_cast<uint32_t>(_mm_cvtsi128_si32(_mm_packus_epi16(v, v)));
  std::memcpy(p, &x, 4);
}
inline __m128i Abs16(__m128i x) { return _mm_max_epi16(x, _mm_sub_epi16(_mm_setzero_si128(), x)); }
inline __m128i Select(__m128i mask, __m128i yes, __m128i no) {
  return _mm_or_si128(_mm_and_si128(mask, yes), _mm_andnot_si128(mask, no));
}

template <int kType, int kBpp>
inline void UnfilterPixels(const uint8_t* in, const uint8_t* prev, uint8_t* out, size_t row_bytes) {
  const __m128i low_byte = _mm_set1_epi16(0xff);
  __m128i a = _mm_setzero_si128(), c = _mm_setzero_si128();  // left and upper-left pixels
  for (size_t i = 0; i < row_bytes; i += kBpp) {
    const __m128i x = LoadPixel(in + i), b = LoadPixel(prev + i);
    __m128i pred;
    if (kType == 1) {
      pred = a;
    } else if (kType == 3) {
      pred = _mm_srli_epi16(_mm_add_epi16(a, b), 1);
    } else {  // Paeth, as Paeth() above
      const __m128i bc = _mm_sub_epi16(b, c), ac = _mm_sub_epi16(a, c);
      const __m128i pa = Abs16(bc), pb = Abs16(ac), pc = Abs16(_mm_add_epi16(bc, ac));
      const __m128i not_a = _mm_or_si128(_mm_cmpgt_epi16(pa, pb), _mm_cmpgt_epi16(pa, pc));
      pred = Select(not_a, Select(_mm_cmpgt_epi16(pb, pc), c, b), a);
    }
    a = _mm_and_si128(_mm_add_epi16(x, pred), low_byte);
    StorePixel(out + i, a);
    c = b;
  }
}
#endif

// Undoes one row's filter (PNG spec, section 9): `in` holds row_bytes filtered bytes, `prev` the
// previous row unfiltered (all zeros for the first row), `out` receives the row. Returns false for
// an unknown filter type. Sub, Average and Paeth depend on the pixel to the left, so they run
// pixel by pixel; for 3- and 4-byte pixels all channels of a pixel go through SSE2 at once.
template <int kBpp>
inline bool Unfilter(int type, const uint8_t* in, const uint8_t* prev, uint8_t* out, size_t row_bytes) {
  switch (type) {
    case 0:
      std::memcpy(out, in, row_bytes);
      return true;
    case 2:
      for (size_t i = 0; i < row_bytes; ++i) out[i] = uint8_t(in[i] + prev[i]);
      return true;
#if defined(__SSE2__)
    case 1:
      if (kBpp >= 3) return UnfilterPixels<1, kBpp>(in, prev, out, row_bytes), true;
      break;
    case 3:
      if (kBpp >= 3) return UnfilterPixels<3, kBpp>(in, prev, out, row_bytes), true;
      break;
    case 4:
      if (kBpp >= 3) return UnfilterPixels<4, kBpp>(in, prev, out, row_bytes), true;
      break;
#endif
    default:
      break;
  }
  switch (type) {
    case 1:
      for (size_t i = 0; i < row_bytes; ++i) out[i] = uint8_t(in[i] + (i >= kBpp ? out[i - kBpp] : 0));
      return true;
    case 3:
      for (size_t i = 0; i < row_bytes; ++i)
        out[i] = uint8_t(in[i] + (((i >= kBpp ? out[i - kBpp] : 0) + prev[i]) >> 1));
      return true;
    case 4:
      for (size_t i = 0; i < kBpp; ++i) out[i] = uint8_t(in[i] + prev[i]);  // Paeth(0, b, 0) = b
      for (size_t i = kBpp; i < row_bytes; ++i) out[i] = uint8_t(in[i] + Paeth(out[i - kBpp], prev[i], prev[i - kBpp]));
      return true;
    default:
      return false;
  }
}

// Per-thread scratch buffers, grown as needed and kept (a 640x480 colour frame needs about 2 MB):
// fresh pages are expensive (page faults, zeroing), and a decoder that allocates its buffers per
// call pays for them on every frame.
enum Scratch { kJoinedIdat, kFiltered, kUnfiltered, kScratchCount };
inline uint8_t* ThreadScratch(Scratch which, size_t bytes) {
  thread_local std::vector<uint8_t> buffers[kScratchCount];
  std::vector<uint8_t>& b = buffers[which];
  if (b.size() < bytes) b.resize(bytes);
  return b.data();
}

}  // namespace png_fast_read_detail

namespace {

// The common path of both entry points: chunks, IDAT inflated, rows unfiltered. sixteen: accept
// only 16-bit grey (the output is CV_16UC1, host order); else 8-bit grey / RGB / RGBA (CV_8UC3 BGR).
PngFastReadResult Decode(const uint8_t* data, size_t size, uint64_t max_pixels, bool sixteen) {
  using namespace png_fast_read_detail;
  PngFastReadResult r;
  auto result = [&](PngFastReadResult::Status s, const std::string& why) {
    r.status = s;
    r.message = why;
    r.image.release();
    return r;
  };
  static const uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (size < 8 || std::memcmp(data, kSignature, 8) != 0)
    return result(PngFastReadResult::kUnsupported, "not a PNG file");
  uint32_t width = 0, height = 0;
  int channels = 0;
  bool have_header = false, have_end = false;
  std::vector<const uint8_t*> idat_ptr;
  std::vector<uint32_t> idat_len;
  size_t idat_total = 0;
  for (size_t off = 8; !have_end;) {
    if (size - off < 12) return result(PngFastReadResult::kError, "truncated PNG (no IEND chunk)");
    const uint32_t len = Be32(data + off);
    if (len > 0x7fffffffu || size - off - 12 < len)
      return result(PngFastReadResult::kError, "truncated PNG (chunk runs past the end of the file)");
    const uint8_t* type = data + off + 4;
    const uint8_t* body = data + off + 8;
    if (libdeflate_crc32(0, type, len + 4) != Be32(body + len))
      return result(PngFastReadResult::kError, "corrupt PNG (CRC mismatch in chunk '" +
                                                   std::string(reinterpret_cast<const char*>(type), 4) + "')");
    if (std::memcmp(type, "IHDR", 4) == 0) {
      if (len != 13)
        return result(PngFastReadResult::kError, "corrupt PNG (IHDR of " + std::to_string(len) + " bytes)");
      width = Be32(body);
      height = Be32(body + 4);
      const int depth = body[8], colour = body[9], interlace = body[12];
      if (width == 0 || height == 0 || width > (1u << 24) || height > (1u << 24))
        return result(PngFastReadResult::kError,
                      "corrupt PNG (image size " + std::to_string(width) + "x" + std::to_string(height) + ")");
      if (uint64_t(width) * height > max_pixels)
        return result(PngFastReadResult::kError, "PNG header claims " + std::to_string(width) + "x" +
                                                     std::to_string(height) + " pixels, more than the limit of " +
                                                     std::to_string(max_pixels));
      channels = sixteen ? (colour == 0 ? 2 : 0) : colour == 0 ? 1 : colour == 2 ? 3 : colour == 6 ? 4 : 0;
      if (depth != (sixteen ? 16 : 8) || channels == 0 || interlace != 0 || body[10] != 0 || body[11] != 0)
        return result(PngFastReadResult::kUnsupported, "PNG kind left to OpenCV");
      have_header = true;
    } else if (std::memcmp(type, "IDAT", 4) == 0) {
      idat_ptr.push_back(body);
      idat_len.push_back(len);
      idat_total += len;
    } else if (std::memcmp(type, "IEND", 4) == 0) {
      have_end = true;
    } else if (!(type[0] & 0x20)) {  // an unknown critical chunk (PLTE can only come with palettes)
      return result(PngFastReadResult::kUnsupported, "PNG kind left to OpenCV");
    }
    off += 12 + size_t(len);
  }
  if (!have_header) return result(PngFastReadResult::kError, "corrupt PNG (no IHDR chunk)");
  if (idat_total == 0) return result(PngFastReadResult::kError, "corrupt PNG (no image data)");
  const uint8_t* z = idat_ptr[0];
  if (idat_ptr.size() > 1) {
    uint8_t* joined = ThreadScratch(kJoinedIdat, idat_total);
    size_t at = 0;
    for (size_t k = 0; k < idat_ptr.size(); ++k) {
      std::memcpy(joined + at, idat_ptr[k], idat_len[k]);
      at += idat_len[k];
    }
    z = joined;
  }
  const size_t row_bytes = size_t(width) * channels, stride = row_bytes + 1;
  // Deflate expands at most 1032:1, so a stream too short for the claimed size is refused before
  // the buffers for that size are allocated.
  if (uint64_t(idat_total) * 1032 + 1024 < uint64_t(stride) * height)
    return result(PngFastReadResult::kError, "truncated or corrupt PNG (" + std::to_string(idat_total) +
                                                 " bytes of image data cannot hold " + std::to_string(width) + "x" +
                                                 std::to_string(height) + " pixels)");
  uint8_t* raw = ThreadScratch(kFiltered, stride * height + 16);  // slack: 4-byte pixel loads (LoadPixel)
  // NULL actual size: the stream must inflate to exactly the image's filtered size.
  const libdeflate_result inflated =
      libdeflate_zlib_decompress(ThreadDecompressor(), z, idat_total, raw, stride * height, nullptr);
  if (inflated != LIBDEFLATE_SUCCESS)
    return result(PngFastReadResult::kError,
                  inflated == LIBDEFLATE_SHORT_OUTPUT || inflated == LIBDEFLATE_INSUFFICIENT_SPACE
                      ? "corrupt PNG (image data of the wrong size)"
                      : "corrupt PNG (bad zlib stream)");
  // The unfiltered image in PNG order, with 16 bytes of slack for the 4-byte pixel stores (which
  // spill into the next row's first byte before that row is written).
  uint8_t* pix = ThreadScratch(kUnfiltered, row_bytes * height + 16);
  const std::vector<uint8_t> zeros(row_bytes + 16, 0);
  for (uint32_t y = 0; y < height; ++y) {
    const uint8_t* in = raw + y * stride;
    const uint8_t* prev = y > 0 ? pix + (y - 1) * row_bytes : zeros.data();
    uint8_t* out = pix + y * row_bytes;
    const bool ok = channels == 3   ? Unfilter<3>(in[0], in + 1, prev, out, row_bytes)
                    : channels == 4 ? Unfilter<4>(in[0], in + 1, prev, out, row_bytes)
                    : channels == 2 ? Unfilter<2>(in[0], in + 1, prev, out, row_bytes)
                                    : Unfilter<1>(in[0], in + 1, prev, out, row_bytes);
    if (!ok) return result(PngFastReadResult::kError, "corrupt PNG (filter type " + std::to_string(in[0]) + ")");
  }
  if (sixteen) {  // PNG samples are big-endian
    r.image.create(int(height), int(width), CV_16UC1);
    for (uint32_t y = 0; y < height; ++y) {
      const uint8_t* p = pix + y * row_bytes;
      uint16_t* o = r.image.ptr<uint16_t>(int(y));
      for (uint32_t x = 0; x < width; ++x) o[x] = uint16_t((p[2 * x] << 8) | p[2 * x + 1]);
    }
    r.status = PngFastReadResult::kOk;
    return r;
  }
  r.image.create(int(height), int(width), CV_8UC3);
  for (uint32_t y = 0; y < height; ++y) {
    const uint8_t* p = pix + y * row_bytes;
    uint8_t* o = r.image.ptr<uint8_t>(int(y));
    if (channels == 1) {
      for (uint32_t x = 0; x < width; ++x, o += 3) o[0] = o[1] = o[2] = p[x];
    } else {
      for (uint32_t x = 0; x < width; ++x, o += 3, p += channels) {
        o[0] = p[2];
        o[1] = p[1];
        o[2] = p[0];
      }
    }
  }
  r.status = PngFastReadResult::kOk;
  return r;
}

}  // namespace

PngFastReadResult DecodePngFast(const uint8_t* data, size_t size, uint64_t max_pixels) {
  return Decode(data, size, max_pixels, false);
}
PngFastReadResult DecodePngFast16(const uint8_t* data, size_t size, uint64_t max_pixels) {
  return Decode(data, size, max_pixels, true);
}

}  // namespace recon
