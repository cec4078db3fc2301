// The relative-pose edge residual of optim/pose_graph.h (the top of that file defines it), shared
// by the pose graph and by bundle adjustment's relative-pose priors so both weigh an edge alike.
// Ceres-free templates (T = double or a Ceres Jet). Thread safe (pure functions).
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <sstream>
#include <string>

#include "pipeline/core/error.h"

namespace recon {
namespace optim_internal {

// delta = j_from_i * (world_from_i)^-1 * world_from_j; e = [delta.t ; 2 delta.q.vec()] (6 values),
// poses given as world_from_cam translation (t) and Eigen quaternion (q, x y z w).
template <typename T>
void EdgeError(const Eigen::Quaterniond& z_q, const Eigen::Vector3d& z_t, const T* ti, const T* qi, const T* tj,
               const T* qj, T* e) {
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_i(ti), t_j(tj);
  const Eigen::Map<const Eigen::Quaternion<T>> q_i(qi), q_j(qj);
  const Eigen::Quaternion<T> q_i_inv = q_i.conjugate();
  const Eigen::Quaternion<T> q_ij = q_i_inv * q_j;
  const Eigen::Matrix<T, 3, 1> t_ij = q_i_inv * (t_j - t_i);
  const Eigen::Quaternion<T> zq = z_q.cast<T>();
  Eigen::Quaternion<T> dq = zq * q_ij;
  const Eigen::Matrix<T, 3, 1> dt = zq * t_ij + z_t.cast<T>();
  // q and -q are the same rotation: take the representative with w >= 0 so the error is small.
  const T sign = dq.w() < T(0) ? T(-1) : T(1);
  e[0] = dt.x();
  e[1] = dt.y();
  e[2] = dt.z();
  e[3] = T(2) * sign * dq.x();
  e[4] = T(2) * sign * dq.y();
  e[5] = T(2) * sign * dq.z();
}

// sqrt_info with sqrt_info^T sqrt_info = information, for symmetric PSD information (eigen-based,
// so singular information, e.g. a plane leaving a direction unconstrained, is allowed). Throws
// InputError(where) for non-finite, asymmetric or indefinite information.
inline Eigen::Matrix<double, 6, 6> SqrtInformation(const Eigen::Matrix<double, 6, 6>& info, const std::string& where) {
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  if (!info.allFinite()) throw InputError(where, "information matrix has non-finite entries");
  const double scale = std::max(info.cwiseAbs().maxCoeff(), 1e-300);
  if ((info - info.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw InputError(where, "information matrix is not symmetric");
  Eigen::SelfAdjointEigenSolver<Matrix6d> es(0.5 * (info + info.transpose()));
  const Eigen::Matrix<double, 6, 1> ev = es.eigenvalues();
  if (ev.minCoeff() < -1e-9 * std::max(ev.maxCoeff(), 0.0) || ev.maxCoeff() <= 0.0) {
    std::ostringstream os;
    os << "information matrix is not positive semi-definite (eigenvalues " << ev.transpose() << ")";
    throw InputError(where, os.str());
  }
  const Eigen::Matrix<double, 6, 1> sq = ev.cwiseMax(0.0).cwiseSqrt();
  return sq.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace optim_internal
}  // namespace recon
