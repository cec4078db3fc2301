#include "pipeline/io/exr_fast_read.h"

#include <emmintrin.h>  // SSE2
#include <openexr.h>
#if defined(__linux__)
#include <sys/mman.h>
#include <sys/stat.h>
#endif

#include <cstdint>
#include <cstring>
#include <vector>

#include "pipeline/io/libdeflate_thread.h"

namespace recon {

namespace exr_fast_read_detail {
// Maps the pages of a freshly allocated image in one system call before the decoder writes them.
// A large allocation comes from fresh pages, and on this project's virtual machines faulting them
// in one by one costs about twice populating them at once
// (benchmarks/runtime/results/2026-12-18-figures-from-comments.md). That matters for the
// decoded-depth cache (io/depth_cache.h), which keeps every frame's depth. Pages already mapped are
// left as they are; a kernel without MADV_POPULATE_WRITE (< 5.14) returns an error, which is
// ignored.
inline void PopulateForWrite(void* data, size_t bytes) {
#if defined(__linux__)
  constexpr int kPopulateWrite = 23;  // MADV_POPULATE_WRITE (Linux 5.14), not in older headers
  const uintptr_t page = 4096, begin = (reinterpret_cast<uintptr_t>(data) + page - 1) & ~(page - 1),
                  end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(page - 1);
  if (bytes >= (size_t{256} << 10) && end > begin)
    (void)::madvise(reinterpret_cast<void*>(begin), end - begin, kPopulateWrite);
#else
  (void)data;
  (void)bytes;
#endif
}

// ZIP / ZIPS chunk of a one-channel part, decoded into the channel's decode_to_ptr (rows of the
// chunk contiguous there): zlib stream -> scratch, then OpenEXR's predictor (each byte the running
// sum of the deltas, offset 128) and de-interleave (first half of the bytes are the even ones,
// second half the odd ones). A chunk stored raw (packed size = unpacked size) is copied as is.
inline exr_result_t DecodeZipChunkDirect(exr_decode_pipeline_t* decode) {
  libdeflate_decompressor* inflater = ThreadDecompressor();
  thread_local std::vector<uint8_t> scratch;
  const size_t n = decode->chunk.unpacked_size, packed = decode->chunk.packed_size;
  uint8_t* out = decode->channels[0].decode_to_ptr;
  if (!out || n != static_cast<size_t>(decode->chunk.width) * decode->chunk.height * 4) return EXR_ERR_CORRUPT_CHUNK;
  if (packed == n) {
    std::memcpy(out, decode->packed_buffer, n);
    return EXR_ERR_SUCCESS;
  }
  if (!inflater) return EXR_ERR_OUT_OF_MEMORY;
  if (scratch.size() < n) scratch.resize(n);
  size_t got = 0;
  if (libdeflate_zlib_decompress(inflater, decode->packed_buffer, packed, scratch.data(), n, &got) !=
          LIBDEFLATE_SUCCESS ||
      got != n)
    return EXR_ERR_CORRUPT_CHUNK;
  uint8_t* t = scratch.data();
  // Predictor: t[0] stays, t[i] = t[i - 1] + t[i] - 128 (mod 256), i.e. the running sum of the
  // bytes minus 128, started at +128. 16 bytes at a time: an in-register prefix sum (4 shifted
  // adds) plus the previous block's last byte.
  size_t i = 0;
  __m128i carry = _mm_set1_epi8(static_cast<char>(-128));
  const __m128i bias = _mm_set1_epi8(static_cast<char>(-128));
  for (; i + 16 <= n; i += 16) {
    __m128i x = _mm_add_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(t + i)), bias);
    x = _mm_add_epi8(x, _mm_slli_si128(x, 1));
    x = _mm_add_epi8(x, _mm_slli_si128(x, 2));
    x = _mm_add_epi8(x, _mm_slli_si128(x, 4));
    x = _mm_add_epi8(x, _mm_slli_si128(x, 8));
    x = _mm_add_epi8(x, carry);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(t + i), x);
    carry = _mm_srli_si128(x, 15);  // the last byte, broadcast (SSE2)
    carry = _mm_unpacklo_epi8(carry, carry);
    carry = _mm_shuffle_epi32(_mm_unpacklo_epi16(carry, carry), 0);
  }
  for (uint8_t prev = static_cast<uint8_t>(_mm_cvtsi128_si32(carry)); i < n; ++i)
    prev = t[i] = static_cast<uint8_t>(prev + t[i] - 128);
  // De-interleave: out[2 k] = t[k], out[2 k + 1] = t[half + k].
  const uint8_t* even = t;
  const uint8_t* odd = t + (n + 1) / 2;
  size_t k = 0;
  for (; 2 * k + 32 <= n; k += 16) {
    const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(even + k));
    const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(odd + k));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 2 * k), _mm_unpacklo_epi8(a, b));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 2 * k + 16), _mm_unpackhi_epi8(a, b));
  }
  even += k;
  odd += k;
  for (i = 2 * k; i + 1 < n; i += 2) {
    out[i] = *even++;
    out[i + 1] = *odd++;
  }
  if (n % 2) out[n - 1] = *even;
  return EXR_ERR_SUCCESS;
}

// EXR data is little-endian: the direct ZIP path needs no byte swap only on such a host.
constexpr bool kLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

inline void StoreMessage(exr_const_context_t ctxt, exr_result_t code, const char* msg) {
  void* user = nullptr;
  if (exr_get_user_data(ctxt, &user) == EXR_ERR_SUCCESS && user) {
    std::string* out = static_cast<std::string*>(user);
    if (out->empty()) *out = std::string(exr_get_error_code_as_string(code)) + ": " + (msg ? msg : "");
  }
}
}  // namespace exr_fast_read_detail

ExrFastReadResult ReadExrFloatChannel(const std::string& path, const char* channel) {
  return ReadExrFloatChannel(path, std::vector<std::string>{channel});
}

ExrFastReadResult ReadExrFloatChannel(const std::string& path, const std::vector<std::string>& wanted) {
  ExrFastReadResult r;
  std::string error;
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.error_handler_fn = &exr_fast_read_detail::StoreMessage;
  init.user_data = &error;
  exr_context_t ctxt = nullptr;
  auto fail = [&](const std::string& what) {
    r.status = ExrFastReadResult::kError;
    r.message = error.empty() ? what : what + " (" + error + ")";
    r.image.release();
    return r;
  };
  if (exr_start_read(&ctxt, path.c_str(), &init) != EXR_ERR_SUCCESS) {
    exr_finish(&ctxt);
    return fail("not an OpenEXR file");
  }
  struct Finish {
    exr_context_t* c;
    ~Finish() { exr_finish(c); }
  } finish{&ctxt};
  exr_storage_t storage;
  if (exr_get_storage(ctxt, 0, &storage) != EXR_ERR_SUCCESS) return fail("unreadable header");
  if (storage != EXR_STORAGE_SCANLINE) {
    r.status = ExrFastReadResult::kNotScanline;
    return r;
  }
  const exr_attr_chlist_t* channels = nullptr;
  exr_attr_box2i_t dw;
  int32_t lines_per_chunk = 0;
  if (exr_get_channels(ctxt, 0, &channels) != EXR_ERR_SUCCESS || !channels ||
      exr_get_data_window(ctxt, 0, &dw) != EXR_ERR_SUCCESS ||
      exr_get_scanlines_per_chunk(ctxt, 0, &lines_per_chunk) != EXR_ERR_SUCCESS || lines_per_chunk <= 0)
    return fail("unreadable header");
  const exr_attr_chlist_entry_t* z = nullptr;
  for (size_t k = 0; k < wanted.size() && !z; ++k)
    for (int c = 0; c < channels->num_channels; ++c)
      if (wanted[k] == channels->entries[c].name.str) z = &channels->entries[c];
  if (!z) {
    std::string names;
    for (const std::string& n : wanted) names += (names.empty() ? "'" : ", '") + n + "'";
    return fail("EXR has no " + names + " channel");
  }
  const char* channel = z->name.str;
  r.channel = channel;
  if (z->pixel_type != EXR_PIXEL_FLOAT) return fail(std::string("EXR channel '") + channel + "' is not float32");
  if (z->x_sampling != 1 || z->y_sampling != 1) return fail(std::string("EXR channel '") + channel + "' is subsampled");
  const int64_t w = static_cast<int64_t>(dw.max.x) - dw.min.x + 1, h = static_cast<int64_t>(dw.max.y) - dw.min.y + 1;
  // Bounded before the allocation (a few header bytes can claim gigapixels): at most 2^26 pixels
  // (color_image.h kMaxImagePixels; this file stays free of rgbd-recon headers), and for the
  // uncompressed, RLE and deflate kinds no more channel bytes than the file can hold (deflate <= 1032:1).
  if (w <= 0 || h <= 0 || w * h > (int64_t(1) << 26)) return fail("implausible data window");
  exr_compression_t stored = EXR_COMPRESSION_NONE;
  struct stat st;
  if (exr_get_compression(ctxt, 0, &stored) == EXR_ERR_SUCCESS &&
      (stored == EXR_COMPRESSION_NONE || stored == EXR_COMPRESSION_RLE || stored == EXR_COMPRESSION_ZIPS ||
       stored == EXR_COMPRESSION_ZIP) &&
      ::stat(path.c_str(), &st) == 0 && static_cast<int64_t>(st.st_size) * 1032 < w * h * 4)
    return fail("data window of " + std::to_string(w) + " x " + std::to_string(h) + " larger than the file can hold");
  r.image.create(static_cast<int>(h), static_cast<int>(w), CV_32FC1);
  exr_fast_read_detail::PopulateForWrite(r.image.data, r.image.total() * sizeof(float));
  exr_decode_pipeline_t decoder = EXR_DECODE_PIPELINE_INITIALIZER;
  exr_compression_t compression = EXR_COMPRESSION_NONE;
  bool first = true;
  for (int64_t y = dw.min.y; y <= dw.max.y; y += lines_per_chunk) {
    exr_chunk_info_t chunk;
    if (exr_read_scanline_chunk_info(ctxt, 0, static_cast<int>(y), &chunk) != EXR_ERR_SUCCESS ||
        (first ? exr_decoding_initialize(ctxt, 0, &chunk, &decoder) : exr_decoding_update(ctxt, 0, &chunk, &decoder)) !=
            EXR_ERR_SUCCESS) {
      exr_decoding_destroy(ctxt, &decoder);
      return fail("corrupt chunk at scanline " + std::to_string(y));
    }
    const int64_t row = static_cast<int64_t>(chunk.start_y) - dw.min.y;
    if (row < 0 || row + chunk.height > h) {
      exr_decoding_destroy(ctxt, &decoder);
      return fail("chunk outside the data window at scanline " + std::to_string(y));
    }
    for (int c = 0; c < decoder.channel_count; ++c) {
      exr_coding_channel_info_t& ch = decoder.channels[c];
      if (std::strcmp(ch.channel_name, channel) == 0) {
        ch.decode_to_ptr = reinterpret_cast<uint8_t*>(r.image.ptr<float>(static_cast<int>(row)));
        ch.user_pixel_stride = sizeof(float);
        ch.user_line_stride = static_cast<int32_t>(sizeof(float) * w);
        ch.user_bytes_per_element = sizeof(float);
        ch.user_data_type = EXR_PIXEL_FLOAT;
      } else {
        ch.decode_to_ptr = nullptr;  // other channels are skipped
      }
    }
    if (first && exr_decoding_choose_default_routines(ctxt, 0, &decoder) != EXR_ERR_SUCCESS) {
      exr_decoding_destroy(ctxt, &decoder);
      return fail("no decoder for this file");
    }
    if (first && exr_fast_read_detail::kLittleEndian && decoder.channel_count == 1 && decoder.decompress_fn &&
        exr_get_compression(ctxt, 0, &compression) == EXR_ERR_SUCCESS &&
        (compression == EXR_COMPRESSION_ZIP || compression == EXR_COMPRESSION_ZIPS)) {
      decoder.decompress_fn = &exr_fast_read_detail::DecodeZipChunkDirect;  // straight into the rows
      decoder.unpack_and_convert_fn = nullptr;
    }
    first = false;
    if (exr_decoding_run(ctxt, 0, &decoder) != EXR_ERR_SUCCESS) {
      exr_decoding_destroy(ctxt, &decoder);
      return fail("corrupt chunk at scanline " + std::to_string(y));
    }
  }
  exr_decoding_destroy(ctxt, &decoder);
  r.status = ExrFastReadResult::kOk;
  return r;
}

}  // namespace recon
