// Iterative rigid fit with residual-based outlier removal: the transform step of seed 000
// (step 9, eq. 3). FitRigid (core/rigid_fit.h) on the current inliers, then the worst pairs are
// dropped and the fit repeated until the mean squared residual is under a threshold, the
// iteration budget is spent, or too few points remain.
//
// Input: corresponding 3-D points source[i] <-> target[i] (metres, each in its own camera frame).
// Output: target_from_source (p_target = T * p_source), i.e. j_from_i for a pair (i, j).
// Note on eq. 3: the seed prints MSE_k as the mean of |residual| (no square). The default
// criterion here is the mean of squared residuals (m^2, the usual MSE, what FitRigid reports);
// the literal eq. 3 quantity is available as an additional criterion (max_mean_residual_m).
// Thread safe (pure function). Never throws on bad geometry: the status says what happened.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"

namespace recon {

enum class IterativeFitStatus : uint8_t {
  kConverged = 0,     // the convergence criteria hold on the final inliers
  kNotConverged = 1,  // iteration budget spent, or nothing left to drop, with the error still too large
  kTooFewPoints = 2,  // fewer than min_inliers points (at the start, or dropping would go below)
  kDegenerate = 3,    // the inliers are all equal or collinear: rotation undetermined
};
const char* ToString(IterativeFitStatus s);

enum class OutlierRejection : uint8_t {
  kSigma = 0,     // drop every inlier whose residual exceeds sigma_factor * RMS of the inliers
  kFraction = 1,  // drop the worst ceil(drop_fraction * n_inliers) inliers
};
Choices<OutlierRejection> OutlierRejectionChoices();  // "sigma" | "fraction"
std::string ToString(OutlierRejection r);

struct IterativeFitOptions {
  double max_mse_m2 = 4e-4;  // converged when mean squared residual of the inliers <= this, m^2 (4e-4 = 2 cm RMS); > 0
  double max_mean_residual_m = 0.0;  // if > 0, also require mean |residual| (eq. 3 as printed) <= this, m
  int max_iterations = 20;           // maximum number of fits (the first included); >= 1
  OutlierRejection rejection = OutlierRejection::kSigma;  // how the worst pairs are chosen
  double sigma_factor = 2.5;                              // kSigma: residual threshold in units of the inlier RMS; > 0
  double drop_fraction = 0.1;        // kFraction: fraction of the inliers dropped per iteration; in (0, 1)
  int min_inliers = 6;               // never fit fewer points than this; >= 3
  double min_inlier_fraction = 0.2;  // never keep fewer than this fraction of the input; in [0, 1]
  // Throws ConfigError naming the key ("iterative_fit.<field>") and the value.
  void Check() const;
};

struct IterativeFitResult {
  IterativeFitStatus status = IterativeFitStatus::kTooFewPoints;
  Rigid3d target_from_source;        // of the last successful fit (identity if none succeeded)
  int iterations = 0;                // number of FitRigid calls made
  double mse_m2 = 0.0;               // mean squared residual over the final inliers, m^2
  double mean_residual_m = 0.0;      // mean |residual| over the final inliers (eq. 3), m
  int num_inliers = 0;               // count of ones in inlier_mask
  std::vector<uint8_t> inlier_mask;  // per input pair: 1 = used by the final fit; same size as the input
  bool ok() const { return status == IterativeFitStatus::kConverged; }
};

// source.size() == target.size() (RECON_CHECK). options.Check() is called.
IterativeFitResult FitRigidIterative(const std::vector<Eigen::Vector3d>& source,
                                     const std::vector<Eigen::Vector3d>& target,
                                     const IterativeFitOptions& options = {});

template <class V> void Visit(V& v, IterativeFitOptions& o) {
  v("max_mse_m2", o.max_mse_m2, "m^2", "converged when the inliers' mean squared residual is below", Positive());
  v("max_mean_residual_m", o.max_mean_residual_m, "m", "also require mean |residual| (eq. 3) below this (0 = off)",
    Min(0));
  v("max_iterations", o.max_iterations, "", "fits at most", Min(1));
  v("rejection", o.rejection, "", "which pairs are dropped between fits", OutlierRejectionChoices());
  v("sigma_factor", o.sigma_factor, "", "sigma: drop residuals above this many RMS", Positive());
  v("drop_fraction", o.drop_fraction, "", "fraction: drop this share of the worst per fit", Range(1e-6, 0.999999));
  v("min_inliers", o.min_inliers, "", "never fit fewer points", Min(3));
  v("min_inlier_fraction", o.min_inlier_fraction, "", "never keep fewer than this share of the input", Range(0, 1));
}

}  // namespace recon
