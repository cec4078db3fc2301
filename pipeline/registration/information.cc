#include "pipeline/registration/information.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>

#include "pipeline/core/error.h"

namespace recon {
Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

Matrix6d PointToPointInformation(const std::vector<Eigen::Vector3d>& source_points, const Rigid3d& target_from_source,
                                 double sigma_m, const std::vector<uint8_t>& mask) {
  RECON_CHECK(sigma_m > 0);
  RECON_CHECK(mask.empty() || mask.size() == source_points.size());
  const Eigen::Matrix3d R = target_from_source.R();
  const Eigen::Vector3d& t = target_from_source.translation;
  // Sum of J^T J with J = [I | -[a]x], a = T p: blocks [[n I, -[S]x], [[S]x, sum(|a|^2 I - a a^T)]].
  double count = 0;
  Eigen::Vector3d sum_a = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_aat = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < source_points.size(); ++i) {
    if (!mask.empty() && !mask[i]) continue;
    const Eigen::Vector3d a = R * source_points[i] + t;
    count += 1;
    sum_a += a;
    sum_aat += a * a.transpose();
  }
  Matrix6d H = Matrix6d::Zero();
  H.topLeftCorner<3, 3>() = count * Eigen::Matrix3d::Identity();
  H.topRightCorner<3, 3>() = -Skew(sum_a);
  H.bottomLeftCorner<3, 3>() = Skew(sum_a);
  H.bottomRightCorner<3, 3>() = sum_aat.trace() * Eigen::Matrix3d::Identity() - sum_aat;
  return H / (sigma_m * sigma_m);
}

Matrix6d PointToPlaneInformation(const std::vector<Eigen::Vector3d>& source_points,
                                 const std::vector<Eigen::Vector3d>& target_normals, const Rigid3d& target_from_source,
                                 double sigma_m, const std::vector<uint8_t>& mask) {
  RECON_CHECK(sigma_m > 0);
  RECON_CHECK(source_points.size() == target_normals.size());
  RECON_CHECK(mask.empty() || mask.size() == source_points.size());
  const Eigen::Matrix3d R = target_from_source.R();
  const Eigen::Vector3d& t = target_from_source.translation;
  Matrix6d H = Matrix6d::Zero();
  Eigen::Matrix<double, 6, 1> J;
  for (size_t i = 0; i < source_points.size(); ++i) {
    if (!mask.empty() && !mask[i]) continue;
    const Eigen::Vector3d& nrm = target_normals[i];
    J.head<3>() = nrm;
    J.tail<3>() = (R * source_points[i] + t).cross(nrm);
    H.selfadjointView<Eigen::Lower>().rankUpdate(J);
  }
  H.triangularView<Eigen::StrictlyUpper>() = H.transpose();
  return H / (sigma_m * sigma_m);
}

Matrix6d InformationOfInverse(const Matrix6d& information, const Rigid3d& target_from_source) {
  // S = T^-1, T' = D T  =>  S' = S D^-1 = (S D^-1 S^-1) S, so x' = -Ad_S x with
  // Ad_S = [[R_s, [t_s]x R_s], [0, R_s]] (translation first); Info' = A^-T Info A^-1, A = -Ad_S.
  const Rigid3d S = target_from_source.Inverse();
  const Eigen::Matrix3d Rs = S.R();
  Matrix6d A = Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = -Rs;
  A.topRightCorner<3, 3>() = -Skew(S.translation) * Rs;
  A.bottomRightCorner<3, 3>() = -Rs;
  const Matrix6d Ainv = A.inverse();
  Matrix6d out = Ainv.transpose() * information * Ainv;
  return 0.5 * (out + out.transpose());
}

int InformationRank(const Matrix6d& information, double rel_tol) {
  Eigen::SelfAdjointEigenSolver<Matrix6d> es(0.5 * (information + information.transpose()), Eigen::EigenvaluesOnly);
  const auto ev = es.eigenvalues();
  const double top = ev.cwiseAbs().maxCoeff();
  if (!(top > 0)) return 0;
  int rank = 0;
  for (int i = 0; i < 6; ++i)
    if (ev(i) > rel_tol * top) ++rank;
  return rank;
}

AlignmentQuality EvaluateCorrespondences(const std::vector<Eigen::Vector3d>& source,
                                         const std::vector<Eigen::Vector3d>& target, const Rigid3d& target_from_source,
                                         double max_distance_m) {
  RECON_CHECK(source.size() == target.size());
  AlignmentQuality q;
  q.num_correspondences = static_cast<int>(source.size());
  double sum_sq = 0;
  for (size_t i = 0; i < source.size(); ++i) {
    const double d2 = (target[i] - target_from_source * source[i]).squaredNorm();
    if (d2 <= max_distance_m * max_distance_m) {
      ++q.num_inliers;
      sum_sq += d2;
    }
  }
  if (q.num_correspondences > 0) q.fitness = double(q.num_inliers) / q.num_correspondences;
  if (q.num_inliers > 0) q.inlier_rmse_m = std::sqrt(sum_sq / q.num_inliers);
  return q;
}

}  // namespace recon
