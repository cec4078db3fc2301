// Direct linear transforms of Dahinden's calibration (seed 002): the weighted homography between
// two 2-D point sets and the 3x4 projection matrix from 2-D/3-D pairs, both with Hartley's
// normalisation (centroid to the origin, mean distance sqrt(2) resp. sqrt(3)), and the
// decomposition P = K R [I | -C] (RQ of the left 3x3, K with a positive diagonal).
// Pixels (u right, v down); 3-D points in the range sensor's frame, metres.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

namespace recon {

// H with dst ~ H src minimising sum w_i |A_i h|^2 (the thesis' weighted DLT); w empty = all 1.
// nullopt with fewer than 4 pairs of positive weight or a degenerate configuration.
std::optional<Eigen::Matrix3d> WeightedHomographyDlt(const std::vector<Eigen::Vector2d>& src,
                                                     const std::vector<Eigen::Vector2d>& dst,
                                                     const std::vector<double>& w = {});
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& p);

// P with x ~ P [X; 1]; nullopt with fewer than 6 pairs or a degenerate configuration. Scaled so that
// the third row of the left 3x3 has unit norm and points in front (positive depth) come out positive.
std::optional<Eigen::Matrix<double, 3, 4>> ProjectionMatrixDlt(const std::vector<Eigen::Vector3d>& X,
                                                               const std::vector<Eigen::Vector2d>& x);

struct ProjectionDecomposition {
  Eigen::Matrix3d K;                            // upper triangular, K(2,2) = 1, positive focal lengths
  Eigen::Matrix3d camera_from_sensor_rotation;  // R, det +1
  Eigen::Vector3d centre;                       // C: camera centre in the sensor frame, m
  Eigen::Matrix4d camera_from_sensor() const;   // [R | -R C]
};
ProjectionDecomposition DecomposeProjectionMatrix(const Eigen::Matrix<double, 3, 4>& P);

}  // namespace recon
