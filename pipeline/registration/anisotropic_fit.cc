#include "pipeline/registration/anisotropic_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <string>

#include "pipeline/core/error.h"

namespace recon {
AnisotropicFitResult FitRigidAnisotropic(const std::vector<Eigen::Vector3d>& source,
                                         const std::vector<Eigen::Vector3d>& target, const Intrinsics& k,
                                         const Rigid3d& initial, const AnisotropicFitOptions& o,
                                         const std::vector<uint8_t>& mask) {
  RECON_CHECK(source.size() == target.size());
  RECON_CHECK(mask.empty() || mask.size() == source.size());
  AnisotropicFitResult out;
  out.target_from_source = initial;
  std::vector<size_t> idx;
  for (size_t i = 0; i < source.size(); ++i)
    if ((mask.empty() || mask[i]) && source[i].z() > 0 && target[i].z() > 0) idx.push_back(i);
  if (idx.size() < 3) return out;
  std::vector<Eigen::Matrix3d> cov_s(idx.size()), cov_t(idx.size());
  for (size_t m = 0; m < idx.size(); ++m) {
    cov_s[m] = o.noise.Covariance(source[idx[m]], k);
    cov_t[m] = o.noise.Covariance(target[idx[m]], k);
  }
  Rigid3d T = initial;
  // One pass of the normal equations at T: H, g, chi2 (Huber-weighted when robust).
  auto accumulate = [&](const Rigid3d& T, bool robust, Matrix6d* H, Eigen::Matrix<double, 6, 1>* g) {
    H->setZero();
    g->setZero();
    double chi2 = 0;
    const Eigen::Matrix3d R = T.R();
    for (size_t m = 0; m < idx.size(); ++m) {
      const Eigen::Vector3d p = T * source[idx[m]];
      const Eigen::Vector3d r = p - target[idx[m]];
      // PointNoiseModel::ResidualCovariance, from the per-point covariances computed once above.
      const Eigen::Matrix3d W = (R * cov_s[m] * R.transpose() + cov_t[m]).inverse();
      const double e2 = r.dot(W * r);
      chi2 += e2;
      double w = 1.0;
      if (robust && o.huber_scale > 0) {
        const double e = std::sqrt(e2);
        if (e > o.huber_scale) w = o.huber_scale / e;
      }
      Eigen::Matrix<double, 3, 6> J;
      J.leftCols<3>().setIdentity();
      J.rightCols<3>() = -Skew(p);
      *H += w * J.transpose() * W * J;
      *g += w * J.transpose() * W * r;
    }
    return chi2;
  };
  Matrix6d H;
  Eigen::Matrix<double, 6, 1> g;
  for (int it = 0; it < o.max_iterations; ++it) {
    accumulate(T, true, &H, &g);
    const Eigen::LDLT<Matrix6d> ldlt(H);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return out;
    const Eigen::Matrix<double, 6, 1> dx = -ldlt.solve(g);
    if (!dx.allFinite()) return out;
    const Eigen::Vector3d theta = dx.tail<3>();
    const double angle = theta.norm();
    const Eigen::Quaterniond dq =
        angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, theta / angle)) : Eigen::Quaterniond::Identity();
    const Rigid3d D(dq, dx.head<3>());
    T = D * T;
    out.iterations = it + 1;
    if (dx.norm() < o.min_step) break;
  }
  out.chi2 = accumulate(T, false, &H, &g);
  out.information = H;
  out.target_from_source = T;
  out.ok = true;
  return out;
}

}  // namespace recon
