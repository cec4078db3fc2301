// Options of stage filter_correspondences with their field table; header-only, so that a stage that reads
// them (refine_bundle, align_pairs) needs neither this stage's library nor its StageDef.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/correspondence/pair_matcher_options.h"
#include "pipeline/stage/stage.h"

namespace recon {

enum class PairMode : uint8_t {
  kConsecutive = 0,  // (i, i+1)
  kWindow = 1,       // (i, i+1..i+window)
};
// The YAML names ("consecutive", "window"), also written as the reason column of pairs.tsv.
inline Choices<PairMode> PairModeChoices() {
  return Choices<PairMode>({{"consecutive", PairMode::kConsecutive}, {"window", PairMode::kWindow}});
}

struct PairSelectionOptions {
  PairMode mode = PairMode::kConsecutive;
  int window = 1;  // frames, partners per frame in window mode
};

// The pair chain (matching, filters) plus which pairs and what is written.
struct FilterCorrespondencesOptions : PairChainOptions {
  PairSelectionOptions pairs;
  int picture_every = 50;            // draw pair k when k % picture_every == 0 (0 = no pictures)
  double true_inlier_m = 0.02;       // m, with reference poses: a match is true when the true motion
                                     // maps it within this distance (quality.csv, precision/recall)
  double max_failed_fraction = 0.5;  // share of failed pairs above which the stage fails
  void Check() const {
    CheckUnder("stages.filter_correspondences.", [&] { PairChainOptions::Check(); });
  }
};

template <class V> void Visit(V& v, PairSelectionOptions& o) {
  v("mode", o.mode, "", "consecutive (i, i+1), or window (i with the next `window` frames)", PairModeChoices());
  v("window", o.window, "frames", "partners per frame in window mode", Min(1));
}
template <class V> void Visit(V& v, FilterCorrespondencesOptions& o) {
  v.Section("pairs", o.pairs, "which frame pairs");
  Visit(v, static_cast<PairChainOptions&>(o));  // matching, filters
  v("picture_every", o.picture_every, "pairs", "draw every n-th pair as a PNG (0 = none)", Min(0));
  v("true_inlier_m", o.true_inlier_m, "m", "with reference poses: true inlier distance for precision/recall",
    Positive());
  v("max_failed_fraction", o.max_failed_fraction, "", "share of failed pairs above which the stage fails", Range(0, 1));
}

inline FilterCorrespondencesOptions FilterCorrespondencesOptionsFromJob(const JobSpec& job) {
  return StageOptionsFromJob<FilterCorrespondencesOptions>(job, StageId::kFilterCorrespondences);
}

}  // namespace recon
