// Memory of bundle adjustment (bundle_adjustment.h RunBundleAdjustment), estimated from its inputs
// before the tracks are built, for the job's memory budget (core/memory_budget.h).
//
// Upper bound, bytes: every match gives at most two observations and one landmark, so
//   observations <= 2 x matches, landmarks <= matches, and
//   bytes = observations x kBaBytesPerObservation + landmarks x kBaBytesPerLandmark
//         + frames^2 x kBaBytesPerFramePair
// kBaBytesPerObservation: a residual block of 3 residuals (pixel + depth) on 4 + 3 + 3 parameters:
//   its Jacobian (3 x 10 doubles = 240) and residuals in Ceres's evaluator, the residual block, cost
//   functor and loss (~150), the track bookkeeping here (~100): 512.
// kBaBytesPerLandmark: 3 doubles, Ceres's parameter block (~100) and its 3 x 3 block of the Schur
//   elimination with the F-blocks of its row (~100): 256.
// kBaBytesPerFramePair: the reduced camera matrix of SPARSE_SCHUR holds a 6 x 6 double block per
//   pair of frames sharing a landmark, at most frames^2 of them (288), plus the sparse
//   factorisation's fill (as much again): 576.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "pipeline/optim/bundle_adjustment.h"

namespace recon {

constexpr uint64_t kBaBytesPerObservation = 512;
constexpr uint64_t kBaBytesPerLandmark = 256;
constexpr uint64_t kBaBytesPerFramePair = 576;

inline uint64_t BundleAdjustmentMemoryBytes(size_t frames, const std::vector<BaMatchList>& matches) {
  uint64_t m = 0;
  for (const BaMatchList& l : matches) m += l.matches.size();
  return 2 * m * kBaBytesPerObservation + m * kBaBytesPerLandmark + uint64_t(frames) * frames * kBaBytesPerFramePair;
}

// Windowed adjustment (options.window_frames > 0, session over 1.5 windows): `concurrent` windows
// live at once, each with its frames and context frames on either side (the last window may be 1.5
// windows long) and the matches touching them; a match is in the windows of its two frames, so the
// windows in memory hold about 2 x concurrent x window / frames of the session's matches.
inline uint64_t BundleAdjustmentMemoryBytes(size_t frames, const std::vector<BaMatchList>& matches,
                                            const BundleAdjustmentOptions& o, int concurrent) {
  if (o.window_frames <= 0 || 2 * frames <= 3 * static_cast<size_t>(o.window_frames))
    return BundleAdjustmentMemoryBytes(frames, matches);
  const uint64_t c = static_cast<uint64_t>(std::max(concurrent, 1));
  const uint64_t window = (3 * uint64_t(o.window_frames) + 1) / 2 + 2 * uint64_t(std::max(o.window_context_frames, 0));
  const double share = std::min(1.0, 2.0 * double(c) * double(window) / double(frames));
  return static_cast<uint64_t>(share * double(BundleAdjustmentMemoryBytes(0, matches))) +
         c * window * window * kBaBytesPerFramePair;
}

}  // namespace recon
