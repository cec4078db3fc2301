// Stage filter_correspondences: 20_features/ -> 30_correspondences/.
//
// Pairs: consecutive frames (the paper), or each frame with the next `window` frames. Per pair:
// descriptor matching (Lowe ratio, mutual check, Laplacian gating for SURF, Hamming for binary
// descriptors), then the ordered filter chain of pipeline/correspondence/filter_chain.h
// (angle, lift, distance, rigid_distance, area, curvature, RANSAC; each on or off by the list).
// Artifacts (in <workspace>/<session>/30_correspondences/):
//   pairs.tsv                 i, j, why the pair was chosen
//   NNNNNN_NNNNNN.corr        matches with the filter that rejected each (corr_file.h)
//   stats.csv                 per pair: status, counts after every step, time per step (us)
//   quality.csv               with reference poses: per pair, true inliers among the matches with
//                             depth, kept true/false, and per filter the true/false matches it removed
//   pictures/NNNNNN_NNNNNN.png  chosen pairs drawn as in the paper's Figs. 5-7
//   manifest.yaml             written last
// A pair that fails (too few matches / with depth / inliers) is recorded with its reason code and
// the stage goes on; it fails only when more than max_failed_fraction of the pairs fail.
// Curvatures are computed once per frame and shared by its pairs. OpenMP over frames, then over
// pairs; randomness seeded from (job seed, i, j): identical output for any thread count.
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
  void Check() const;
};

template <class V> void Visit(V& v, PairSelectionOptions& o) {
  v("mode", o.mode, "", "consecutive (i, i+1), or window (i with the next `window` frames)",
    PairModeChoices());
  v("window", o.window, "frames", "partners per frame in window mode", Min(1));
}
template <class V> void Visit(V& v, FilterCorrespondencesOptions& o) {
  v.Section("pairs", o.pairs, "which frame pairs");
  Visit(v, static_cast<PairChainOptions&>(o));  // matching, filters
  v("picture_every", o.picture_every, "pairs", "draw every n-th pair as a PNG (0 = none)", Min(0));
  v("true_inlier_m", o.true_inlier_m, "m", "with reference poses: true inlier distance for precision/recall", Positive());
  v("max_failed_fraction", o.max_failed_fraction, "", "share of failed pairs above which the stage fails", Range(0, 1));
}

FilterCorrespondencesOptions FilterCorrespondencesOptionsFromJob(const JobSpec& job);
const StageDef& FilterCorrespondencesStage();

}  // namespace recon
