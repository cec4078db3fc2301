// Robust rigid transform between corresponding 3-D point sets: the RANSAC variant of seed 004
// (quadruples, GOODSAC, K-means) and a standard adaptive RANSAC. Every transform estimate,
// minimal or final, is recon::FitRigid (pipeline/core/rigid_fit.h).
//
// kPaperGoodsac (seed 004, Algorithm 1 and section IV-B):
//  1. L = ceil(log(p_fail) / log(1 - p_good^4)) iterations (p_good 0.8, p_fail 1e-4: 17.48 -> 18);
//     each draws a quadruple of distinct correspondences, fits (R, t) and counts the inliers,
//     dis(p'_i, R p_i + t) <= inlier_threshold_m (0.15); the largest inlier set C_list wins
//     (ties: the earlier one).
//  2. GOODSAC: goodsac_candidates quadruples drawn from C_list, each "good" (all six source
//     distances >= goodsac_min_spread_m, at most 10 draws per candidate; the paper's reason: close
//     points give an inaccurate transform), each giving a candidate transform.
//  3. K-means with two clusters over the candidates (feature: translation in m and rotation vector
//     in rad times kmeans_rotation_scale_m), keep the larger cluster, repeat while it holds at least
//     goodsac_max_kept (50) candidates ("clustered into two categories, the bigger one repeats until
//     the number of transformations is below 50"). Initial centres: the candidate nearest the
//     coordinate-wise median and the candidate farthest from it (deterministic); ties go to the
//     first cluster.
//  4. The kept cluster's representative is its candidate nearest the cluster centroid (the
//     paper scores every remaining candidate; the cluster is consistent by construction, and the
//     final refit below recomputes the inliers anyway).
// kAdaptive: minimal 3-point samples (rejected when a source distance < goodsac_min_spread_m or the
//  fit is degenerate), iterations N = log(1 - confidence) / log(1 - w^3), w the best inlier ratio
//  so far, clamped to [min_iterations, max_iterations].
// Final step of both (refine = true): refit on the inliers, then up to refine_iterations times
//  refit on the correspondences passing the tight gate
//      r_i <= min(inlier_threshold_m, max(refine_min_threshold_m, refine_sigma_factor * m * s_i)),
//  r_i the residual, s_i its noise scale (1, or z_i^2 with kDepthSquared, z_i the mean depth of
//  the pair: triangulation sensors such as the Kinect and stereo have depth noise growing as z^2),
//  m = median of r_i / s_i over the current fit set, until that set stops changing. This keeps
//  the near outliers the 0.15 m gate lets in (10 cm at 0.6 m depth is 30 sigma of Kinect noise)
//  out of the final fit. refine = false: one refit on the inliers (the paper).
// Reported inliers (the kept set): with kept_sigma_factor > 0 the same gate with that factor
//  (and the final fit's m); with kept_sigma_factor = 0, every correspondence within
//  inlier_threshold_m of the final transform (the paper). The depth-scaled gate keeps out the
//  wrong matches a few cm off at short range that the paper's 0.15 m set lets in.
//  Use residual_scale = kNone for sensors with depth-independent noise (e.g. laser scans).
//  weighted_refit (with kDepthSquared): the refits weight correspondence i by 1 / s_i^2, the
//  inverse of its depth-noise variance, so the far, noisy points pull less on the transform.
//  Off by default: on tum_fr1_rpy it worsened the median pair error against the reference poses
//  (the near points alone constrain the rotation less), although it fits the near matches better.
//  kept_max_residual_m > 0 additionally caps the kept set's residual r_i at that distance: the
//  kept set then claims "these matches agree with the motion within X". Far Kinect matches have
//  residuals of a few cm from noise and depth quantisation alone (growing smoothly with depth),
//  which a fixed truth threshold counts as wrong; the cap trades their recall for precision and
//  also helps align_pairs, whose fits on the kept set are unweighted.
//  Figures for both options: benchmarks/accuracy/results/2026-12-18-figures-from-comments.md.
//
// Randomness: std::mt19937_64 seeded with `seed` only; results are identical across runs and
// thread counts. Failure: fewer than 4 (paper) / 3 (adaptive) correspondences, or no sample with a
// non-degenerate fit -> ok = false. Pure function, thread safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/correspondence/filters.h"

namespace recon {

enum class RansacMethod : uint8_t { kPaperGoodsac = 0, kAdaptive = 1 };
const char* ToString(RansacMethod m);  // "paper_goodsac", "adaptive"

enum class ResidualScale : uint8_t { kNone = 0, kDepthSquared = 1 };
const char* ToString(ResidualScale r);  // "none", "depth_squared"

struct RansacOptions {
  RansacMethod method = RansacMethod::kPaperGoodsac;
  double inlier_threshold_m = 0.15;  // inlier when |p_t - (R p_s + t)| <= this, m, > 0
  // kPaperGoodsac
  double p_good = 0.8;                   // probability that a correspondence is good, (0, 1)
  double p_fail = 1e-4;                  // accepted probability of L consecutive failures, (0, 1)
  int goodsac_candidates = 50;           // candidate quadruples drawn from the inlier set (paper: at most 50), >= 1
  int goodsac_max_kept = 50;             // cluster until fewer candidates than this remain, >= 2
  double goodsac_min_spread_m = 0.05;    // min source distance inside a sample (both methods), m, >= 0
  double kmeans_rotation_scale_m = 1.0;  // metres per radian in the K-means transform feature, > 0
  // kAdaptive
  double confidence = 0.9999;  // (0, 1)
  int min_iterations = 10;     // >= 1
  int max_iterations = 2000;   // >= min_iterations
  // Final refit
  bool refine = true;                     // robust refit loop (header); false = one refit on the inliers
  int refine_iterations = 2;              // >= 1
  double refine_sigma_factor = 3.0;       // > 0
  double refine_min_threshold_m = 0.002;  // m, > 0
  ResidualScale residual_scale = ResidualScale::kDepthSquared;  // noise scale s_i of the tight gates
  double kept_sigma_factor = 5.0;    // tight gate of the kept set; 0 = paper (inlier_threshold_m), >= 0
  double kept_max_residual_m = 0.0;  // and at most this residual (0 = no cap), m, >= 0 (header)
  bool weighted_refit = false;       // refits weighted by 1 / s_i^2 (with kDepthSquared; header)
  void Check() const;
};

// The minimal fits of both methods (k = 3 or 4 correspondences src[idx[a]] -> tgt[idx[a]]): the
// least-squares rigid transform in closed form (Horn's quaternion matrix, its largest eigenvalue
// by Newton's method on the characteristic quartic from the bound (G_s + G_t) / 2, QCP, the
// eigenvector from cofactors: no SVD, no allocation), equal to FitRigid's up to rounding; samples
// with (nearly) collinear points on either side go through FitRigid, which rejects the degenerate
// ones. False when degenerate.
bool FitMinimalSample(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& tgt, const int* idx,
                      int k, Rigid3d* out);

// L of seed 004: ceil(log(p_fail) / log(1 - p_good^sample_size)), at least 1.
int PaperRansacIterations(double p_good, double p_fail, int sample_size = 4);

struct RansacResult {
  bool ok = false;
  Rigid3d target_from_source;   // maps source points onto target points
  std::vector<int> inliers;     // indices into the input, ascending: the kept set (header)
  int iterations = 0;           // hypothesis samples drawn (L for the paper method)
  int candidates = 0;           // GOODSAC candidate transforms generated
  int candidates_kept = 0;      // candidates left after the K-means reduction
  int refit_points = 0;         // correspondences in the final fit
  int refine_iterations = 0;    // tight-gate refits done
  double rmse_m = 0.0;          // RMS residual of the final fit over its fit points, m
  double residual_scale = 0.0;  // m of the final fit (median r_i / s_i), m or 1/m with kDepthSquared
};

RansacResult EstimateRigidRansac(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
                                 const RansacOptions& opts, uint64_t seed);

// Runs EstimateRigidRansac on the kept entries of `set` and marks the kept non-inliers kRansac;
// result->inliers are then indices into `set`. On failure nothing is marked and result->ok is
// false. result may be nullptr.
FilterStats RansacFilter(const RansacOptions& opts, uint64_t seed, CorrespondenceSet* set, RansacResult* result);

}  // namespace recon
