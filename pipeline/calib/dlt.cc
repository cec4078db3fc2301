#include "pipeline/calib/dlt.h"

#include <Eigen/Dense>
#include <cmath>

namespace recon {
namespace {

// Similarity moving the centroid to the origin and the mean distance to sqrt(dim).
template <int D> Eigen::Matrix<double, D + 1, D + 1> Normaliser(const std::vector<Eigen::Matrix<double, D, 1>>& p) {
  Eigen::Matrix<double, D, 1> c = Eigen::Matrix<double, D, 1>::Zero();
  for (const auto& q : p) c += q;
  c /= static_cast<double>(p.size());
  double mean = 0;
  for (const auto& q : p) mean += (q - c).norm();
  mean /= static_cast<double>(p.size());
  const double s = mean > 1e-12 ? std::sqrt(static_cast<double>(D)) / mean : 1.0;
  Eigen::Matrix<double, D + 1, D + 1> T = Eigen::Matrix<double, D + 1, D + 1>::Identity();
  T.template topLeftCorner<D, D>() *= s;
  T.template topRightCorner<D, 1>() = -s * c;
  return T;
}

}  // namespace

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& p) {
  const Eigen::Vector3d q = H * p.homogeneous();
  return q.hnormalized();
}

std::optional<Eigen::Matrix3d> WeightedHomographyDlt(const std::vector<Eigen::Vector2d>& src,
                                                     const std::vector<Eigen::Vector2d>& dst,
                                                     const std::vector<double>& w) {
  if (src.size() != dst.size() || (!w.empty() && w.size() != src.size())) return std::nullopt;
  std::vector<Eigen::Vector2d> s, d;
  std::vector<double> ww;
  for (size_t i = 0; i < src.size(); ++i) {
    const double wi = w.empty() ? 1.0 : w[i];
    if (!(wi > 0)) continue;
    s.push_back(src[i]);
    d.push_back(dst[i]);
    ww.push_back(wi);
  }
  if (s.size() < 4) return std::nullopt;
  const Eigen::Matrix3d Ts = Normaliser<2>(s), Td = Normaliser<2>(d);
  // Accumulate A^T W A (9x9) instead of A: the pair count can be tens of thousands.
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  for (size_t i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d a = Ts * s[i].homogeneous();
    const Eigen::Vector3d b = Td * d[i].homogeneous();
    Eigen::Matrix<double, 9, 1> r1, r2;
    r1 << Eigen::Vector3d::Zero(), -b.z() * a, b.y() * a;
    r2 << b.z() * a, Eigen::Vector3d::Zero(), -b.x() * a;
    AtA += ww[i] * (r1 * r1.transpose() + r2 * r2.transpose());
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(AtA);
  if (es.info() != Eigen::Success) return std::nullopt;
  // Degenerate (collinear points): the null space is more than one-dimensional.
  if (es.eigenvalues()(1) < 1e-12 * std::max(1.0, es.eigenvalues()(8))) return std::nullopt;
  const Eigen::Matrix<double, 9, 1> h = es.eigenvectors().col(0);
  Eigen::Matrix3d Hn;
  Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  Eigen::Matrix3d H = Td.inverse() * Hn * Ts;
  if (std::abs(H(2, 2)) > 1e-12) H /= H(2, 2);
  return H;
}

std::optional<Eigen::Matrix<double, 3, 4>> ProjectionMatrixDlt(const std::vector<Eigen::Vector3d>& X,
                                                               const std::vector<Eigen::Vector2d>& x) {
  if (X.size() != x.size() || X.size() < 6) return std::nullopt;
  const Eigen::Matrix4d TX = Normaliser<3>(X);
  const Eigen::Matrix3d Tx = Normaliser<2>(x);
  Eigen::Matrix<double, 12, 12> AtA = Eigen::Matrix<double, 12, 12>::Zero();
  for (size_t i = 0; i < X.size(); ++i) {
    const Eigen::Vector4d P = TX * X[i].homogeneous();
    const Eigen::Vector3d p = Tx * x[i].homogeneous();
    Eigen::Matrix<double, 12, 1> r1, r2;
    r1 << Eigen::Vector4d::Zero(), -p.z() * P, p.y() * P;
    r2 << p.z() * P, Eigen::Vector4d::Zero(), -p.x() * P;
    AtA += r1 * r1.transpose() + r2 * r2.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> es(AtA);
  if (es.info() != Eigen::Success) return std::nullopt;
  if (es.eigenvalues()(1) < 1e-12 * std::max(1.0, es.eigenvalues()(11))) return std::nullopt;
  const Eigen::Matrix<double, 12, 1> v = es.eigenvectors().col(0);
  Eigen::Matrix<double, 3, 4> Pn;
  Pn << v.segment<4>(0).transpose(), v.segment<4>(4).transpose(), v.segment<4>(8).transpose();
  Eigen::Matrix<double, 3, 4> P = Tx.inverse() * Pn * TX;
  P /= P.block<1, 3>(2, 0).norm();
  // Sign: the majority of the points must have positive depth.
  int positive = 0;
  for (const auto& q : X) positive += (P.row(2) * q.homogeneous()) > 0 ? 1 : 0;
  if (2 * positive < static_cast<int>(X.size())) P = -P;
  return P;
}

ProjectionDecomposition DecomposeProjectionMatrix(const Eigen::Matrix<double, 3, 4>& P) {
  const Eigen::Matrix3d M = P.leftCols<3>();
  // RQ of M via QR of the row-reversed transpose.
  Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
  J(0, 2) = J(1, 1) = J(2, 0) = 1;
  Eigen::HouseholderQR<Eigen::Matrix3d> qr((J * M).transpose());
  Eigen::Matrix3d Q = qr.householderQ();
  Eigen::Matrix3d R = qr.matrixQR().triangularView<Eigen::Upper>();
  Eigen::Matrix3d K = J * R.transpose() * J;
  Eigen::Matrix3d Rot = J * Q.transpose();
  // Positive diagonal of K.
  for (int i = 0; i < 3; ++i) {
    if (K(i, i) < 0) {
      K.col(i) *= -1;
      Rot.row(i) *= -1;
    }
  }
  ProjectionDecomposition d;
  double scale = K(2, 2);
  // det(Rot) = -1 means P was scaled by a negative factor: flip both.
  if (Rot.determinant() < 0) {
    Rot = -Rot;
    scale = -scale;
  }
  d.K = K / K(2, 2);
  d.camera_from_sensor_rotation = Rot;
  d.centre = -M.inverse() * P.col(3);
  (void)scale;
  return d;
}

Eigen::Matrix4d ProjectionDecomposition::camera_from_sensor() const {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = camera_from_sensor_rotation;
  T.topRightCorner<3, 1>() = -camera_from_sensor_rotation * centre;
  return T;
}

}  // namespace recon
