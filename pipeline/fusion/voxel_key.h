// Integer grid keys shared by the fusion module (internal header).
//
// A cell (ix, iy, iz) with each coordinate in [-2^20, 2^20) packs into 63 bits:
// bits 0-20 ix + 2^20, bits 21-41 iy + 2^20, bits 42-62 iz + 2^20. kEmptyKey (all ones) is never
// a valid key. Sorting packed keys orders cells by (iz, iy, ix). Thread safe (pure functions).
#pragma once

#include <cmath>
#include <cstdint>

namespace recon {
namespace fusion_internal {

constexpr int kKeyBits = 21;
constexpr int64_t kKeyOffset = int64_t{1} << (kKeyBits - 1);
constexpr uint64_t kKeyMask = (uint64_t{1} << kKeyBits) - 1;
constexpr uint64_t kEmptyKey = ~uint64_t{0};

inline bool InKeyRange(int64_t i) { return i >= -kKeyOffset && i < kKeyOffset; }

inline uint64_t PackKey(int64_t ix, int64_t iy, int64_t iz) {
  return static_cast<uint64_t>(ix + kKeyOffset) | (static_cast<uint64_t>(iy + kKeyOffset) << kKeyBits) |
         (static_cast<uint64_t>(iz + kKeyOffset) << (2 * kKeyBits));
}
inline void UnpackKey(uint64_t key, int64_t* ix, int64_t* iy, int64_t* iz) {
  *ix = static_cast<int64_t>(key & kKeyMask) - kKeyOffset;
  *iy = static_cast<int64_t>((key >> kKeyBits) & kKeyMask) - kKeyOffset;
  *iz = static_cast<int64_t>((key >> (2 * kKeyBits)) & kKeyMask) - kKeyOffset;
}
// splitmix64 finaliser: good avalanche, so both high bits (shard) and low bits (slot) are uniform.
inline uint64_t HashKey(uint64_t k) {
  k ^= k >> 30;
  k *= 0xbf58476d1ce4e5b9ull;
  k ^= k >> 27;
  k *= 0x94d049bb133111ebull;
  k ^= k >> 31;
  return k;
}
// Cell index of coordinate x for cells of size `cell` (floor division). Returns false when the
// result is outside the key range or x is not finite.
inline bool CellIndex(double x, double inv_cell, int64_t* i) {
  const double f = std::floor(x * inv_cell);
  if (!(f >= -static_cast<double>(kKeyOffset) && f < static_cast<double>(kKeyOffset))) return false;
  *i = static_cast<int64_t>(f);
  return true;
}

}  // namespace fusion_internal
}  // namespace recon
