// Maximum-likelihood rigid fit of RGB-D point correspondences under the sensor's noise model.
//
// A keypoint's 3-D point inherits the noise of its pixel and of its depth (the session's
// PointNoiseModel, core/sensor.h): its covariance Sigma(X) is thin across the ray, long along it,
// and grows with z^2. The closed-form
// SVD fit (core/rigid_fit.h) weighs every pair alike, so a far point with 3 cm of depth noise pulls
// as hard as a near one with 2 mm. This fit minimises instead
//     sum_k rho( r_k^T (R Sigma(p_k) R^T + Sigma(q_k))^-1 r_k ),  r_k = T p_k - q_k,
// by Gauss-Newton from an initial T (the SVD fit), left perturbation, translation first (the
// convention of registration/information.h), rho a Huber loss with scale huber_scale (sigma units).
// The returned information is the Gauss-Newton Hessian at the solution (without the Huber weights
// below the threshold): 1/m^2 translation block, 1/rad^2 rotation block, in that convention.
// Inputs: source points (source camera frame), target points (target camera frame), metres, and
// the shared intrinsics (fx, fy, cx, cy px). Pure and thread safe.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/sensor.h"
#include "pipeline/core/types.h"
#include "pipeline/registration/information.h"

namespace recon {

struct AnisotropicFitOptions {
  PointNoiseModel noise;     // the sensor's (pair_alignment.h fills it from the frame index)
  int max_iterations = 10;   // Gauss-Newton steps; >= 1
  double huber_scale = 2.0;  // Huber threshold on the Mahalanobis residual, sigma units; 0 = none
  double min_step = 1e-8;    // stop when the step's norm (m and rad) is below this
};

struct AnisotropicFitResult {
  bool ok = false;  // false: fewer than 3 points, or a singular system (T = the initial one)
  Rigid3d target_from_source;
  int iterations = 0;
  double chi2 = 0;  // sum of squared Mahalanobis residuals at the solution
  Matrix6d information = Matrix6d::Zero();
};

// mask: empty (all) or one entry per pair, 1 = use.
AnisotropicFitResult FitRigidAnisotropic(const std::vector<Eigen::Vector3d>& source,
                                         const std::vector<Eigen::Vector3d>& target, const Intrinsics& intrinsics,
                                         const Rigid3d& initial_target_from_source,
                                         const AnisotropicFitOptions& options, const std::vector<uint8_t>& mask = {});

}  // namespace recon
