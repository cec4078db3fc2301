// Core identifiers and rigid transforms shared by every stage.
//
// Conventions (DESIGN.md "Data model"):
//  - frame_id_t is dense in capture order, starting at 0 within a session.
//  - A pair (i, j) always has i < j; its relative pose is stored as j_from_i
//    (maps a point in camera i's frame into camera j's frame).
//  - Timestamps are int64 nanoseconds (source timestamps, e.g. TUM seconds * 1e9).
//  - Transforms are named a_from_b: p_a = a_from_b * p_b. Trajectories store world_from_cam.
//  - Quaternions: Eigen's coeffs() order is (x, y, z, w); every reader/writer says its order.
//  - Units: metres and radians unless a name says otherwise (_deg, _mm, _px, _ns).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <utility>

namespace recon {

using frame_id_t = uint32_t;
using timestamp_ns_t = int64_t;
constexpr frame_id_t kInvalidFrameId = 0xFFFFFFFFu;

struct FramePair {
  frame_id_t i = 0;  // source (earlier) frame
  frame_id_t j = 0;  // target (later) frame; i < j
  bool operator==(const FramePair& o) const { return i == o.i && j == o.j; }
  bool operator<(const FramePair& o) const { return i < o.i || (i == o.i && j < o.j); }
};

// A rigid transform a_from_b: p_a = rotation * p_b + translation. Rotation is kept normalised.
struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : rotation(q.normalized()), translation(t) {}
  Rigid3d(const Eigen::Matrix3d& R, const Eigen::Vector3d& t)
      : rotation(Eigen::Quaterniond(R).normalized()), translation(t) {}
  static Rigid3d FromMatrix(const Eigen::Matrix4d& m) {
    return Rigid3d(Eigen::Matrix3d(m.topLeftCorner<3, 3>()), Eigen::Vector3d(m.topRightCorner<3, 1>()));
  }

  Eigen::Matrix4d ToMatrix() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
    m.topRightCorner<3, 1>() = translation;
    return m;
  }
  Eigen::Matrix3d R() const { return rotation.toRotationMatrix(); }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond qi = rotation.conjugate();
    return Rigid3d(qi, -(qi * translation));
  }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  // (a_from_b * b_from_c) = a_from_c
  Rigid3d operator*(const Rigid3d& o) const {
    return Rigid3d(rotation * o.rotation, rotation * o.translation + translation);
  }
  // Rotation angle in radians, in [0, pi].
  double AngleRad() const { return 2.0 * std::atan2(rotation.vec().norm(), std::abs(rotation.w())); }
};

}  // namespace recon
