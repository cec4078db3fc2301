#include "pipeline/core/sensor.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/error.h"

namespace recon {

void PointNoiseModel::Check(const std::string& prefix) const {
  if (!(pixel_sigma_px > 0) || !std::isfinite(pixel_sigma_px))
    throw ConfigError("must be > 0 px, got " + std::to_string(pixel_sigma_px), prefix + "pixel_sigma_px");
  if (!(depth_sigma_coeff_per_m >= 0) || !std::isfinite(depth_sigma_coeff_per_m))
    throw ConfigError("must be >= 0 (1/m), got " + std::to_string(depth_sigma_coeff_per_m),
                      prefix + "depth_sigma_coeff_per_m");
  if (!(depth_sigma_min_m > 0) || !std::isfinite(depth_sigma_min_m))
    throw ConfigError("must be > 0 m, got " + std::to_string(depth_sigma_min_m), prefix + "depth_sigma_min_m");
}

Eigen::Matrix3d PointNoiseModel::Covariance(const Eigen::Vector3d& X, const Intrinsics& k) const {
  const double z = X.z();
  const double sz = std::max(depth_sigma_min_m, depth_sigma_coeff_per_m * z * z);
  // X = z ((u - cx) / fx, (v - cy) / fy, 1): columns d/du, d/dv, d/dz.
  Eigen::Matrix3d J;
  J << z / k.fx, 0, X.x() / z, 0, z / k.fy, X.y() / z, 0, 0, 1;
  const Eigen::Vector3d var(pixel_sigma_px * pixel_sigma_px, pixel_sigma_px * pixel_sigma_px, sz * sz);
  return J * var.asDiagonal() * J.transpose();
}

Eigen::Matrix3d PointNoiseModel::ResidualCovariance(const Eigen::Vector3d& src, const Eigen::Vector3d& dst,
                                                    const Eigen::Matrix3d& R, const Intrinsics& k) const {
  return Covariance(dst, k) + R * Covariance(src, k) * R.transpose();
}

}  // namespace recon
