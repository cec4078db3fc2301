// Closed-form least-squares rigid transform between corresponding 3-D point sets
// (Arun et al. 1987 / Umeyama 1991), reflection-safe, with optional per-point weights.
//
// Finds target_from_source minimising sum_i w_i |target_i - (R source_i + t)|^2.
// Shared by RANSAC (correspondence/), pairwise alignment (registration/) and evaluation (eval/).
// Thread safe (pure function).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "pipeline/core/types.h"

namespace recon {

enum class RigidFitStatus : uint8_t {
  kOk = 0,
  kTooFewPoints = 1,  // fewer than 3 correspondences (or total weight 0)
  kDegenerate = 2,    // all points equal or collinear on either side: rotation not determined
};
const char* ToString(RigidFitStatus s);

struct RigidFitResult {
  RigidFitStatus status = RigidFitStatus::kTooFewPoints;
  Rigid3d target_from_source;
  double scale = 1.0;  // only != 1 when with_scale (Sim(3), Umeyama)
  double mse = 0.0;    // weighted mean of squared residuals, m^2 (eq. 3 of seed 000 with weights 1)
  bool ok() const { return status == RigidFitStatus::kOk; }
};

// source and target have equal length; weights empty (all 1) or of equal length, >= 0.
// with_scale estimates a similarity (for Sim(3) ATE alignment).
RigidFitResult FitRigid(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
                        const std::vector<double>& weights = {}, bool with_scale = false);

}  // namespace recon
