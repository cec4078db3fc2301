// Information matrix (inverse covariance) and quality figures of a pairwise rigid edge.
//
// Parametrisation (shared with optim/pose_graph.h): the 6-vector x = (rho, theta), TRANSLATION
// FIRST, then rotation (small-angle rotation vector, rad), of a left perturbation of the edge
// T = target_from_source (j_from_i for a pair (i, j)) in the target frame:
//     T' = D * T,  D = (Exp(theta), rho),  i.e.  R' = Exp(theta) R,  t' = Exp(theta) t + rho.
// This is exactly the residual of optim/pose_graph.h: delta = Z * E^-1 (measured j_from_i times
// the inverse of the estimated one, a j_from_j transform), r = (delta.translation,
// 2 * vec(delta.rotation)) ~ (rho, theta), since 2 * vec(Exp(theta)) ~ theta. A graph that stores
// the edge as source_from_target instead converts with InformationOfInverse.
//
// With p'_i = T p_i (the source point mapped into the target frame):
// Point-to-point: residual r_i = T p_i - q_i,        J_i = [ I | -[p'_i]x ]            (3 x 6).
// Point-to-plane: residual r_i = n_i . (T p_i - q_i), J_i = [ n_i^T | (p'_i x n_i)^T ]  (1 x 6).
// Information = sum_i J_i^T J_i / sigma^2 (the Gauss-Newton Hessian of the ICP cost at the
// solution, scaled by the measurement noise). p_i are source points (source frame), q_i target
// points and n_i unit target normals (target frame), metres. Units of the information: 1/m^2 for
// the translation block, 1/rad^2 for the rotation block.
// Thread safe (pure functions).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pipeline/core/types.h"

namespace recon {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

// [v]x: Skew(v) * w = v.cross(w). The rotation columns of the Jacobians above are -[p']x.
Eigen::Matrix3d Skew(const Eigen::Vector3d& v);

// mask: empty (use all) or one entry per point, 1 = use. sigma_m > 0 (RECON_CHECK).
Matrix6d PointToPointInformation(const std::vector<Eigen::Vector3d>& source_points, const Rigid3d& target_from_source,
                                 double sigma_m, const std::vector<uint8_t>& mask = {});
// target_normals[i] is the unit normal at the target point matched to source_points[i].
Matrix6d PointToPlaneInformation(const std::vector<Eigen::Vector3d>& source_points,
                                 const std::vector<Eigen::Vector3d>& target_normals, const Rigid3d& target_from_source,
                                 double sigma_m, const std::vector<uint8_t>& mask = {});

// Information of source_from_target = target_from_source^-1 in the same (dt, dtheta) convention,
// from the information of target_from_source (exact for the linearised model).
Matrix6d InformationOfInverse(const Matrix6d& information, const Rigid3d& target_from_source);

// Numerical rank: eigenvalues > rel_tol * largest eigenvalue.
int InformationRank(const Matrix6d& information, double rel_tol = 1e-9);

struct AlignmentQuality {
  int num_correspondences = 0;  // pairs evaluated
  int num_inliers = 0;          // pairs with |residual| <= max_distance_m
  double fitness = 0.0;         // num_inliers / num_correspondences (0 when none)
  double inlier_rmse_m = 0.0;   // RMS residual over the inliers, m (0 when none)
};

// Quality of target_from_source on paired correspondences source[i] <-> target[i].
AlignmentQuality EvaluateCorrespondences(const std::vector<Eigen::Vector3d>& source,
                                         const std::vector<Eigen::Vector3d>& target, const Rigid3d& target_from_source,
                                         double max_distance_m);

}  // namespace recon
