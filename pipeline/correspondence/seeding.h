// Deterministic seeds for the randomised correspondence steps (DESIGN.md convention 5).
//
// Every random generator in correspondence/ is a std::mt19937_64 seeded from a 64-bit value the
// caller derives from (job seed, pair id) with PairSeed; each step mixes in its own constant
// (StepSeed), so enabling or disabling one filter does not change the random draws of another.
// Pure functions, thread safe.
#pragma once

#include <cstdint>
#include <string>

#include "pipeline/core/seed.h"

namespace recon {

// Seed of the frame pair (i, j) of a job with seed job_seed.
inline uint64_t PairSeed(uint64_t job_seed, uint32_t i, uint32_t j) {
  return MixSeed64(MixSeed64(job_seed) ^ ((uint64_t(i) << 32) | uint64_t(j)));
}

// Seed of one named step (e.g. "ransac") of a pair: FNV-1a of the name mixed with the pair seed.
inline uint64_t StepSeed(uint64_t pair_seed, const std::string& step) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : step) h = (h ^ c) * 0x100000001b3ull;
  return MixSeed64(pair_seed ^ h);
}

}  // namespace recon
