// Prepared frames (pair_matcher.h PrepareFrame: features, lifted points, curvatures) for a list of
// frame pairs, each prepared once when its first pair needs it and released after its last pair,
// so only the frames of the pairs in flight are in memory (not the session's). Released frames'
// memory is reused by the next ones (fresh pages are slow on VMs). Thread safe: pairs on any
// thread call Prepare / Release. Errors: an unreadable frame gives a null Prepare and
// ThrowFirstError's InputError(feat_dir, ...); a frame over the memory budget its MemoryBudgetError
// (core/memory_budget.h: the stage fails, exit 1, not bad input).
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "pipeline/correspondence/pair_matcher.h"
#include "pipeline/features/feature_set.h"
#include "pipeline/io/frame_index.h"

namespace recon {

class FramePreparer {
 public:
  // A frame's features; the default reads <feat_dir>/FeatureFileName(id).
  using FeatureRead = std::function<FeatureSet(frame_id_t)>;
  // frames: those the pairs use (any order); the depth images (for curvatures) from frames_dir.
  FramePreparer(const std::vector<const FrameEntry*>& frames, const std::vector<FramePair>& pairs,
                const FrameIndex& index, const std::string& frames_dir, const std::string& feat_dir,
                const FilterChainOptions& chain, FeatureRead read = nullptr);
  int SlotOf(frame_id_t id) const { return slot_of_[id]; }
  // The prepared frame of slot f, or null when it cannot be read (ThrowFirstError says why).
  const PreparedFrame* Prepare(int f);
  // One pair of slot f is done; the last one frees the frame.
  void Release(int f);
  void ThrowFirstError() const;
  double ThreadSeconds() const;  // summed over frames

 private:
  const std::vector<const FrameEntry*>& frames_;
  const FrameIndex& index_;
  const std::string frames_dir_, feat_dir_;
  const FilterChainOptions& chain_;
  FeatureRead read_;
  std::vector<PreparedFrame> prepared_;
  std::vector<int> slot_of_;
  std::unique_ptr<std::atomic<int>[]> uses_;
  std::unique_ptr<std::once_flag[]> once_;
  std::vector<std::string> error_;
  std::vector<char> over_budget_;  // error_ is a MemoryBudgetError's (char: written from several threads)
  std::vector<double> seconds_;
};

}  // namespace recon
