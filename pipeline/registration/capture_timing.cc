#include "pipeline/registration/capture_timing.h"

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

// The point of keypoint (x, y) with cached depth z, in the camera at the frame time; nullopt when
// its depth-image position has no depth or a point falls behind a camera.
std::optional<Eigen::Vector3d> PointAtCaptureTime(const cv::Mat& depth_m, const Intrinsics& k,
                                                  const DepthWindowLookup& lookup, const CameraTwist& twist,
                                                  const DelayModel& m, double x, double y, double z) {
  const double h = k.height;
  // The camera when the keypoint's colour row was exposed, in the camera at the frame time.
  const Rigid3d frame_from_row = MotionOver(twist, m.colour_readout_s * (y - k.cy) / h);
  const Rigid3d row_from_frame = frame_from_row.Inverse();
  Eigen::Vector3d xg = frame_from_row * k.Backproject(x, y, z);
  double vd = y;  // row of the point in the depth image
  for (int it = 0; it < 2; ++it) {
    const Rigid3d frame_from_depth = MotionOver(twist, m.delay_s + m.depth_readout_s * (vd - k.cy) / h);
    const Eigen::Vector3d xd = frame_from_depth.Inverse() * xg;
    if (!(xd.z() > 0)) return std::nullopt;
    const Eigen::Vector2d uv = k.Project(xd);
    vd = uv.y();
    const float zd = lookup(depth_m, uv.x(), uv.y());
    if (!(zd > 0.f)) return std::nullopt;
    // The depth's point in the colour row's camera; keep the keypoint's ray there.
    z = (row_from_frame * (frame_from_depth * k.Backproject(uv.x(), uv.y(), zd))).z();
    if (!(z > 0)) return std::nullopt;
    xg = frame_from_row * k.Backproject(x, y, z);
  }
  if (!(xg.z() > 0)) return std::nullopt;
  return xg;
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

Rigid3d MotionOver(const CameraTwist& twist, double dt_s) {
  const Eigen::Vector3d phi = twist.w_radps * dt_s;
  const double angle = phi.norm();
  const Eigen::Quaterniond q =
      angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, phi / angle)) : Eigen::Quaterniond::Identity();
  return Rigid3d(q, twist.v_mps * dt_s);
}

int ResampleAtCaptureTime(const cv::Mat& depth_m, const Intrinsics& k, const DepthWindowLookup& lookup,
                          const CameraTwist& twist, const DelayModel& m, FeatureSet* f) {
  RECON_CHECK(f != nullptr);
  if (depth_m.empty() || depth_m.type() != CV_32FC1)
    throw InputError("depth_m", "expected a CV_32FC1 depth image in metres");
  if (!f->has_depth()) return 0;
  int resampled = 0;
  for (size_t i = 0; i < f->size(); ++i) {
    if (!f->HasDepth(i)) continue;
    Keypoint& kp = f->keypoints[i];
    const auto xg = PointAtCaptureTime(depth_m, k, lookup, twist, m, kp.x, kp.y, f->depth_m[i]);
    if (!xg) {
      f->depth_m[i] = 0.f;
      f->points_cam[i] = Eigen::Vector3f::Zero();
      continue;
    }
    f->depth_m[i] = static_cast<float>(xg->z());
    f->points_cam[i] = xg->cast<float>();
    const Eigen::Vector2d px = k.Project(*xg);  // where a global shutter at the frame time saw it
    kp.x = static_cast<float>(px.x());
    kp.y = static_cast<float>(px.y());
    ++resampled;
  }
  return resampled;
}

CaptureTimingCompensator::CaptureTimingCompensator(const FrameIndex& index, std::string frames_dir,
                                                   const std::vector<const FrameEntry*>& frames,
                                                   const std::vector<Rigid3d>& world_from_cam,
                                                   const std::vector<bool>& link_ok, int depth_window_px,
                                                   double min_delay_s)
    : index_(index), frames_dir_(std::move(frames_dir)), lookup_(depth_window_px), min_delay_s_(min_delay_s) {
  RECON_CHECK(frames.size() == world_from_cam.size());
  std::vector<double> t;
  for (const FrameEntry* f : frames) t.push_back(f->timestamp_ns * 1e-9);
  const auto twists = TwistsFromTrajectory(t, world_from_cam, link_ok);
  twist_by_id_.resize(index.frames.size());
  for (size_t k = 0; k < frames.size(); ++k)
    if (frames[k]->id < twist_by_id_.size()) twist_by_id_[frames[k]->id] = twists[k];
}

bool CaptureTimingCompensator::Applies(frame_id_t id) const {
  if (id >= twist_by_id_.size() || !twist_by_id_[id]) return false;
  const FrameEntry& e = index_.frames[id];
  const bool rolling = index_.timing.colour_readout_s > 0 || index_.timing.depth_readout_s > 0;
  return rolling || std::abs((e.depth_timestamp_ns - e.timestamp_ns) * 1e-9) >= min_delay_s_;
}

bool CaptureTimingCompensator::Apply(frame_id_t id, FeatureSet* fs) const {
  if (!Applies(id)) return false;
  const FrameEntry& e = index_.frames[id];
  const cv::Mat depth = LoadExtractedDepth(frames_dir_, e);
  const DelayModel m{(e.depth_timestamp_ns - e.timestamp_ns) * 1e-9, index_.timing.colour_readout_s,
                     index_.timing.depth_readout_s};
  ResampleAtCaptureTime(depth, index_.intrinsics, lookup_, *twist_by_id_[id], m, fs);
  return true;
}

}  // namespace recon
