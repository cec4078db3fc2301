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

#include "pipeline/stage/stage.h"
#include "stages/filter_correspondences/filter_correspondences_options.h"

namespace recon {

const StageDef& FilterCorrespondencesStage();

}  // namespace recon
