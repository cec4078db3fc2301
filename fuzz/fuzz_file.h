// Fuzz-target helper: the readers under test take a path, so each input is written to a per-process
// scratch file first (the file name's extension picks the reader's format where it matters).
#pragma once
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace recon_fuzz {
inline std::string ScratchDir() {
  static const std::string d = [] {
    const std::string p = "/tmp/recon_fuzz_" + std::to_string(::getpid());
    std::filesystem::create_directories(p);
    return p;
  }();
  return d;
}
// Writes data to <scratch>/<name> and returns that path.
inline std::string WriteScratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}
}  // namespace recon_fuzz
