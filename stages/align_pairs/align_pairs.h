// Stage align_pairs: 30_correspondences/ (+ frames, features) -> 40_pairwise/.
//
// Per pair: the closed-form SVD fit of the kept 3-D correspondences, iterated as in seed 000
// (drop the worst pairs, refit, until the MSE is under max_mse_m2), optionally refined by ICP on
// the two depth images (point-to-point, point-to-plane, generalized; PCL), with a 6x6
// information matrix (translation first, then rotation; registration/information.h), fitness,
// inlier RMSE, iterations and a converged flag. When a frame's depth image was taken at another
// time than its colour image (TUM), the keypoints' 3-D points are resampled at the depth's capture
// time with the motion of a first pass and every pair is aligned again (capture_timing). The chained odometry
// (consecutive pairs) is the trajectory; a failed pair is bridged by the documented fallback and marked. Artifacts (in
// <workspace>/<session>/40_pairwise/):
//   edges.bin        every pair's edge (pipeline/registration/edge_file.h)
//   edges.tsv        the same as text
//   trajectory.tum   odometry, camera-to-world (world = first frame's camera), source timestamps
//   metrics.json / metrics.txt, trajectory_top.png, ate_error.png   when reference poses exist:
//                    ATE (TUM protocol) and RPE per frame and per second, and plots
//   manifest.yaml    written last
// OpenMP over pairs; identical output for any thread count.
#pragma once

#include "pipeline/stage/stage.h"
#include "stages/align_pairs/align_pairs_options.h"

namespace recon {

const StageDef& AlignPairsStage();

}  // namespace recon
