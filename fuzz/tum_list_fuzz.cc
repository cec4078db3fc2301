// libFuzzer target: the TUM list parsers (pipeline/sources/frame_source.cc: associations.txt, or
// rgb.txt + depth.txt, groundtruth.txt) and the TUM trajectory reader, on a scratch folder whose
// list files hold the input (split at the first 0x00 byte: before it associations.txt or rgb.txt,
// after it depth.txt and groundtruth.txt).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "pipeline/core/error.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/sources/frame_source.h"

namespace {
void Write(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    const std::string d = "/tmp/recon_tum_list_fuzz_" + std::to_string(::getpid());
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::string text(reinterpret_cast<const char*>(data), size);
  const size_t cut = text.find('\0');
  const std::string a = text.substr(0, cut), b = cut == std::string::npos ? "" : text.substr(cut + 1);
  std::error_code ec;
  for (const char* f : {"associations.txt", "rgb.txt", "depth.txt", "groundtruth.txt"})
    std::filesystem::remove(dir + "/" + f, ec);
  recon::SourceOptions opts;
  for (int variant = 0; variant < 2; ++variant) {
    if (variant == 0) {
      Write(dir + "/associations.txt", a);
    } else {
      std::filesystem::remove(dir + "/associations.txt", ec);
      Write(dir + "/rgb.txt", a);
      Write(dir + "/depth.txt", b);
    }
    Write(dir + "/groundtruth.txt", b);
    try {
      recon::OpenTumFolder(dir, opts);
    } catch (const recon::ReconError&) {
    }
  }
  try {
    recon::ReadTumTrajectory(dir + "/groundtruth.txt");
  } catch (const recon::ReconError&) {
  }
  return 0;
}
