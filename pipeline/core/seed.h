// Deterministic seed mixing shared by every randomised piece (synthetic scenes and noise, RANSAC,
// vocabularies): the SplitMix64 finaliser, a bijective 64-bit mix with good avalanche.
#pragma once

#include <cstdint>

namespace recon {

inline uint64_t MixSeed64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace recon
