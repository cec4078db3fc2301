// Place-recognition score S of a candidate transform (seed 004, section IV.C, eqs. 8-11).
//
// Reading of the seed text (documented because the extraction is noisy):
//  - P   = 3-D points of the query scene's feature correspondences, in the query sensor frame;
//    P'  = the corresponding points of the candidate (database) scene, in the candidate sensor
//          frame; P'' = candidate_from_query * P, so P' and P'' are compared in the same frame.
//  - Angle(p''_i, p'_i): angle between the two rays from the candidate sensor origin to p''_i and
//    to p'_i (the "scanning lines" the points lie on). p''_i is in the cone neighbourhood of p'_i
//    when |Angle| <= Theta (Theta = 3 degrees). Such a pair is "valid".
//  - D'' = |p''_i| and D' = |p'_i|: distances from the candidate sensor origin (the text's
//    D_{p''_i}, D_{p'_i}); D_max: "the maximal distance from the optical center of the laser
//    scanner to a laser point in the scene" (printed p_max, a typo), i.e. the candidate scene's
//    maximum range. Pass it in d_max_m; when d_max_m == 0 it is the largest |p'_i| over all given
//    correspondences (valid or not).
//  - s_i = (1 - |Angle| / Theta) / (1 + (min(D'', D') / D_max)^(2N)), N = 3 (a Butterworth low-pass
//    weight: 1 near the sensor, 1/2 at D_max), and 0 outside the cone.
//  - S = sum s_i / n, with n = the number of valid pairs (eq. 10: "where n is the number of the
//    valid pairs"; option normalise_by_all divides by all pairs instead). For n < 17, S is
//    multiplied by exp(-(n - 17)^2 / (3 * 3)) (eq. 11 prints a + sign, which would reward few
//    pairs; the text calls it a penalty: ALGORITHMS.md). n = 0 gives S = 0.
//  - Same place when S >= accept_threshold (0.5; the paper saw no false positive above 0.47).
// Points at the sensor origin (|p| == 0) have no ray: their pair is invalid.
// Thread safety: pure functions. Failure behaviour: bad options throw ConfigError; size mismatch
// or non-finite points throw InputError("loop_score", reason).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"

namespace recon {

struct LoopScoreOptions {
  double cone_angle_deg = 3.0;    // Theta: cone half-angle of a valid pair, degrees; in (0, 180)
  int butterworth_order = 3;      // N of the range weight 1 / (1 + (D / D_max)^(2N)); >= 1
  double d_max_m = 0.0;           // D_max, metres; 0 = largest |p'| of the given correspondences; >= 0
  int min_valid_pairs = 17;       // below this many valid pairs S is penalised; >= 0
  double penalty_variance = 9.0;  // the 3 x 3 of exp(-(n - 17)^2 / (3 x 3)); > 0
  bool normalise_by_all = false;  // divide by all pairs instead of the valid ones (paper: false)
  double accept_threshold = 0.5;  // same place when S >= this; in [0, 1]

  // Throws ConfigError(message, "loop_score.<field>").
  void Check() const;
};

struct LoopScoreResult {
  double score = 0.0;     // S after the penalty
  double sum_s = 0.0;     // sum of s_i
  int num_pairs = 0;      // correspondences given
  int num_valid = 0;      // pairs inside the cone
  double penalty = 1.0;   // the factor applied (1 when num_valid >= min_valid_pairs)
  double d_max_m = 0.0;   // D_max used
  bool accepted = false;  // score >= accept_threshold
  std::vector<double> s;  // s_i per pair (0 outside the cone)
};

// query_points: P (query sensor frame); candidate_points: P' (candidate sensor frame), same length.
LoopScoreResult ScoreCandidateTransform(const std::vector<Eigen::Vector3d>& query_points,
                                        const std::vector<Eigen::Vector3d>& candidate_points,
                                        const Rigid3d& candidate_from_query, const LoopScoreOptions& options = {});

// Scores each candidate transform (e.g. the GOODSAC survivors) and returns the index of the best
// (the first one on ties), or -1 when candidates is empty; *best receives its result if non-null.
int BestCandidateTransform(const std::vector<Eigen::Vector3d>& query_points,
                           const std::vector<Eigen::Vector3d>& candidate_points, const std::vector<Rigid3d>& candidates,
                           const LoopScoreOptions& options, LoopScoreResult* best = nullptr);

template <class V> void Visit(V& v, LoopScoreOptions& o) {
  v("cone_angle_deg", o.cone_angle_deg, "deg", "Theta: cone half-angle of a valid pair", Range(1e-6, 179.999));
  v("butterworth_order", o.butterworth_order, "", "N of the range weight 1 / (1 + (D / D_max)^(2N))", Min(1));
  v("d_max_m", o.d_max_m, "m", "D_max (0 = farthest candidate point)", Min(0));
  v("min_valid_pairs", o.min_valid_pairs, "", "fewer valid pairs: Gaussian penalty", Min(0));
  v("penalty_variance", o.penalty_variance, "", "the 3 x 3 of exp(-(n - 17)^2 / (3 x 3))", Positive());
  v("normalise_by_all", o.normalise_by_all, "", "divide by all pairs instead of the valid ones");
  v("accept_threshold", o.accept_threshold, "", "same place when S >= this", Range(0, 1));
}

}  // namespace recon
