#include "pipeline/core/rigid_fit.h"

#include <Eigen/SVD>

#include "pipeline/core/error.h"

namespace recon {

const char* ToString(RigidFitStatus s) {
  switch (s) {
    case RigidFitStatus::kOk:
      return "ok";
    case RigidFitStatus::kTooFewPoints:
      return "too_few_points";
    case RigidFitStatus::kDegenerate:
      return "degenerate";
  }
  return "unknown";
}

RigidFitResult FitRigid(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
                        const std::vector<double>& weights, bool with_scale) {
  RECON_CHECK(source.size() == target.size());
  RECON_CHECK(weights.empty() || weights.size() == source.size());
  RigidFitResult r;
  const size_t n = source.size();
  if (n < 3) return r;
  double wsum = 0;
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    wsum += w;
    ms += w * source[i];
    mt += w * target[i];
  }
  if (!(wsum > 0)) return r;
  ms /= wsum;
  mt /= wsum;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var_s = 0;
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    const Eigen::Vector3d ds = source[i] - ms, dt = target[i] - mt;
    cov += w * dt * ds.transpose();
    var_s += w * ds.squaredNorm();
  }
  cov /= wsum;
  var_s /= wsum;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Rank < 2 (all equal or collinear): the rotation about the line is free.
  const double scale_ref = std::max(sv(0), 1e-300);
  if (var_s < 1e-18 || sv(1) < 1e-9 * scale_ref) {
    r.status = RigidFitStatus::kDegenerate;
    return r;
  }
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;  // no reflections
  const Eigen::Matrix3d R = svd.matrixU() * S * svd.matrixV().transpose();
  double c = 1.0;
  if (with_scale) c = (sv.asDiagonal() * S).trace() / var_s;
  const Eigen::Vector3d t = mt - c * R * ms;
  r.status = RigidFitStatus::kOk;
  r.target_from_source = Rigid3d(R, t);
  r.scale = c;
  double e = 0;
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    e += w * (target[i] - (c * (R * source[i]) + t)).squaredNorm();
  }
  r.mse = e / wsum;
  return r;
}

}  // namespace recon
