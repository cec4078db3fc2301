// The bundle-adjustment memory estimate: one adjustment grows with frames^2, windows with the
// frames of the windows in memory at once; sessions of at most 1.5 windows are one adjustment.
#include "pipeline/optim/bundle_adjustment_memory.h"

#include <gtest/gtest.h>

namespace recon {
namespace {

std::vector<BaMatchList> Chain(size_t frames, size_t per_pair) {
  std::vector<BaMatchList> m;
  for (size_t f = 0; f + 1 < frames; ++f)
    m.push_back({frame_id_t(f), frame_id_t(f + 1), std::vector<std::pair<uint32_t, uint32_t>>(per_pair)});
  return m;
}

TEST(OptimBundleAdjustmentMemory, WindowsBoundTheFramePairTermAndShareTheMatches) {
  BundleAdjustmentOptions o;
  o.window_frames = 200;
  o.window_context_frames = 10;
  // At most 1.5 windows: one adjustment, the same estimate.
  const auto short_chain = Chain(300, 400);
  EXPECT_EQ(BundleAdjustmentMemoryBytes(300, short_chain, o, 2), BundleAdjustmentMemoryBytes(300, short_chain));
  // 5000 frames: far below one adjustment, and flat in the session length (the windows in memory
  // hold a shrinking share of a growing session's matches).
  const auto b = Chain(5000, 400), c = Chain(20000, 400);
  const uint64_t wb = BundleAdjustmentMemoryBytes(5000, b, o, 2), wc = BundleAdjustmentMemoryBytes(20000, c, o, 2);
  EXPECT_LT(wb * 10, BundleAdjustmentMemoryBytes(5000, b));
  EXPECT_LE(wc, wb + wb / 100);
  // One window at a time needs less than two.
  EXPECT_LT(BundleAdjustmentMemoryBytes(5000, b, o, 1), wb);
  // Without windows: the whole-session estimate.
  o.window_frames = 0;
  EXPECT_EQ(BundleAdjustmentMemoryBytes(5000, b, o, 2), BundleAdjustmentMemoryBytes(5000, b));
}

}  // namespace
}  // namespace recon
