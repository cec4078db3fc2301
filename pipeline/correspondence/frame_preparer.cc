#include "pipeline/correspondence/frame_preparer.h"

#include <chrono>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"

namespace recon {

FramePreparer::FramePreparer(const std::vector<const FrameEntry*>& frames, const std::vector<FramePair>& pairs,
                             const FrameIndex& index, const std::string& frames_dir, const std::string& feat_dir,
                             const FilterChainOptions& chain, FeatureRead read)
    : frames_(frames),
      index_(index),
      frames_dir_(frames_dir),
      feat_dir_(feat_dir),
      chain_(chain),
      read_(std::move(read)),
      prepared_(frames.size()),
      slot_of_(index.frames.size() + 1, -1),
      uses_(new std::atomic<int>[frames.size()]),
      once_(new std::once_flag[frames.size()]),
      error_(frames.size()),
      over_budget_(frames.size(), 0),
      seconds_(frames.size(), 0.0) {
  for (size_t f = 0; f < frames.size(); ++f) {
    slot_of_[frames[f]->id] = static_cast<int>(f);
    uses_[f] = 0;
  }
  for (const FramePair& pr : pairs) {
    ++uses_[slot_of_[pr.i]];
    ++uses_[slot_of_[pr.j]];
  }
}

const PreparedFrame* FramePreparer::Prepare(int f) {
  std::call_once(once_[f], [&] {
    const auto t0 = std::chrono::steady_clock::now();
    try {
      const frame_id_t id = frames_[f]->id;
      FeatureSet features = read_ ? read_(id) : ReadFeatureFile(JoinPath(feat_dir_, FeatureFileName(id))).features;
      const cv::Mat depth = ChainNeedsCurvature(chain_) ? LoadExtractedDepth(frames_dir_, *frames_[f]) : cv::Mat();
      prepared_[f] = PrepareFrame(std::move(features), depth, index_.intrinsics, chain_);
    } catch (const std::exception& e) {
      error_[f] = e.what();
      over_budget_[f] = dynamic_cast<const MemoryBudgetError*>(&e) != nullptr;
    }
    seconds_[f] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  });
  return error_[f].empty() ? &prepared_[f] : nullptr;
}

void FramePreparer::Release(int f) {
  if (--uses_[f] == 0) prepared_[f] = PreparedFrame();
}

void FramePreparer::ThrowFirstError() const {
  for (size_t f = 0; f < error_.size(); ++f) {
    if (error_[f].empty()) continue;
    if (over_budget_[f]) throw MemoryBudgetError(error_[f]);
    throw InputError(feat_dir_, error_[f]);
  }
}

double FramePreparer::ThreadSeconds() const {
  double s = 0;
  for (double t : seconds_) s += t;
  return s;
}

}  // namespace recon
