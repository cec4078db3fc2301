#include "pipeline/io/exr_depth.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfThreading.h>

#include <cstring>
#include <cstdio>
#include <mutex>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/color_image.h"
#include "pipeline/io/depth_cache.h"
#include "pipeline/io/exr_fast_write.h"
#include "pipeline/io/exr_fast_read.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {
void DisableExrThreads() {
  static std::once_flag once;
  std::call_once(once, [] { Imf::setGlobalThreadCount(0); });
}

// The frame attribute says what the values are; readers that list attributes show it.
const std::vector<std::pair<std::string, std::string>> kDepthExrAttributes = {
    {"units", "m"},
    {"frame", "depth along the colour camera's optical axis, registered to the colour image; 0 = invalid"}};
}  // namespace

std::string WriteDepthExr(const std::string& path, const cv::Mat& depth_m, int deflate_level) {
  RECON_CHECK(depth_m.type() == CV_32FC1);
  std::vector<uint8_t> bytes;
  try {
    bytes = EncodeExrFloatChannel(depth_m, kDepthExrChannels[0], kDepthExrAttributes, deflate_level);
  } catch (const std::exception& e) {
    throw OutputError(path, std::string("cannot encode EXR: ") + e.what());
  }
  ForgetCachedDepth(path);
  WriteFileAtomic(path, bytes.data(), bytes.size());
  return Sha256Hex(bytes.data(), bytes.size());
}

cv::Mat ReadDepthExr(const std::string& path) {
  if (!FileExists(path)) throw InputError(path, "missing depth EXR");
  ExrFastReadResult fast = ReadExrFloatChannel(path, kDepthExrChannels);
  if (fast.status == ExrFastReadResult::kOk) return fast.image;
  if (fast.status == ExrFastReadResult::kError) throw InputError(path, "corrupt or not an EXR file: " + fast.message);
  // Tiled files: the C++ API.
  DisableExrThreads();
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int64_t w64 = int64_t(dw.max.x) - dw.min.x + 1, h64 = int64_t(dw.max.y) - dw.min.y + 1;
    if (w64 <= 0 || h64 <= 0 || w64 * h64 > static_cast<int64_t>(kMaxImagePixels))
      throw InputError(path, "implausible data window " + std::to_string(w64) + " x " + std::to_string(h64));
    const int w = static_cast<int>(w64), h = static_cast<int>(h64);
    RequireMemory(uint64_t(w64 * h64) * sizeof(float), "decoding " + path + " (data window x 4 bytes)");
    const Imf::ChannelList& ch = file.header().channels();
    std::string name;
    const Imf::Channel* z = nullptr;
    for (size_t k = 0; k < kDepthExrChannels.size() && !z; ++k)
      if ((z = ch.findChannel(kDepthExrChannels[k]))) name = kDepthExrChannels[k];
    if (!z) throw InputError(path, "EXR has no Y, Z, depth or R channel");
    if (z->type != Imf::FLOAT) throw InputError(path, "EXR channel '" + name + "' is not float32");
    cv::Mat depth(h, w, CV_32FC1);
    Imf::FrameBuffer fb;
    char* base = reinterpret_cast<char*>(depth.ptr<float>()) -
                 (static_cast<ptrdiff_t>(dw.min.x) + static_cast<ptrdiff_t>(dw.min.y) * w) * sizeof(float);
    fb.insert(name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * w));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return depth;
  } catch (const ReconError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path, std::string("corrupt or not an EXR file: ") + e.what());
  }
}

}  // namespace recon
