#include "pipeline/registration/depth_delay.h"

#include <Eigen/Geometry>
#include <cmath>

#include "pipeline/core/error.h"

namespace recon {
namespace {

// Axis-angle vector of a rotation, rad.
Eigen::Vector3d LogRotation(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd aa(q.normalized());
  return aa.angle() * aa.axis();
}

}  // namespace

std::vector<std::optional<CameraTwist>> TwistsFromTrajectory(const std::vector<double>& t_s,
                                                             const std::vector<Rigid3d>& world_from_cam,
                                                             const std::vector<bool>& link_ok) {
  const size_t n = world_from_cam.size();
  RECON_CHECK(t_s.size() == n);
  RECON_CHECK(n == 0 || link_ok.size() == n - 1);
  std::vector<std::optional<CameraTwist>> out(n);
  for (size_t k = 0; k < n; ++k) {
    const bool back = k > 0 && link_ok[k - 1];
    const bool fwd = k + 1 < n && link_ok[k];
    if (!back && !fwd) continue;
    const size_t a = back ? k - 1 : k, b = fwd ? k + 1 : k;
    const double dt = t_s[b] - t_s[a];
    if (!(dt > 0)) continue;
    const Rigid3d& A = world_from_cam[a];
    const Rigid3d& B = world_from_cam[b];
    const Eigen::Quaterniond k_from_world = world_from_cam[k].rotation.conjugate();
    CameraTwist tw;
    // Rotation a -> b as an axis-angle vector in frame a, then expressed in frame k.
    tw.w_radps = k_from_world * (A.rotation * LogRotation(A.rotation.conjugate() * B.rotation)) / dt;
    tw.v_mps = k_from_world * (B.translation - A.translation) / dt;
    out[k] = tw;
  }
  return out;
}

Rigid3d DepthFromColour(const CameraTwist& twist, double delay_s) {
  const Eigen::Vector3d phi = twist.w_radps * delay_s;
  const double angle = phi.norm();
  const Eigen::Quaterniond q =
      angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, phi / angle)) : Eigen::Quaterniond::Identity();
  const Rigid3d colour_from_depth(q, twist.v_mps * delay_s);
  return colour_from_depth.Inverse();
}

Rigid3d MotionOver(const CameraTwist& twist, double dt_s) { return DepthFromColour(twist, dt_s).Inverse(); }

int ResampleDepthAtDelay(const cv::Mat& depth_m, const Intrinsics& k, const DepthWindowLookup& lookup,
                         const CameraTwist& twist, const DelayModel& m, FeatureSet* f) {
  RECON_CHECK(f != nullptr);
  if (depth_m.empty() || depth_m.type() != CV_32FC1)
    throw InputError("depth_m", "expected a CV_32FC1 depth image in metres");
  if (!f->has_depth()) return 0;
  const double h = k.height;
  int resampled = 0;
  for (size_t i = 0; i < f->size(); ++i) {
    if (!f->HasDepth(i)) continue;
    const Keypoint& kp = f->keypoints[i];
    // Colour row time relative to the frame time; the camera then: frame_from_row.
    const Rigid3d frame_from_row = MotionOver(twist, m.colour_readout_s * (kp.y - k.cy) / h);
    const Rigid3d row_from_frame = frame_from_row.Inverse();
    double z = f->depth_m[i];
    Eigen::Vector3d xg = frame_from_row * k.Backproject(kp.x, kp.y, z);
    double vd = kp.y;
    bool ok = true;
    for (int it = 0; it < 2 && ok; ++it) {
      const Rigid3d frame_from_depth = MotionOver(twist, m.delay_s + m.depth_readout_s * (vd - k.cy) / h);
      const Eigen::Vector3d xd = frame_from_depth.Inverse() * xg;
      if (!(xd.z() > 0)) {
        ok = false;
        break;
      }
      const Eigen::Vector2d uv = k.Project(xd);
      vd = uv.y();
      const float zd = lookup(depth_m, uv.x(), uv.y());
      if (!(zd > 0.f)) {
        ok = false;
        break;
      }
      // The depth's point in the colour row's camera; keep the keypoint's ray there.
      z = (row_from_frame * (frame_from_depth * k.Backproject(uv.x(), uv.y(), zd))).z();
      if (!(z > 0)) {
        ok = false;
        break;
      }
      xg = frame_from_row * k.Backproject(kp.x, kp.y, z);
    }
    if (ok) {
      f->depth_m[i] = static_cast<float>(xg.z());
      f->points_cam[i] = xg.cast<float>();
      ++resampled;
    } else {
      f->depth_m[i] = 0.f;
      f->points_cam[i] = Eigen::Vector3f::Zero();
    }
  }
  return resampled;
}

}  // namespace recon
