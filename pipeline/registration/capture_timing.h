// Capture-time compensation of keypoint 3-D points: the colour/depth time offset ("depth delay")
// and rolling-shutter readout of either image.
//
// A keypoint's 3-D point is its colour pixel back-projected at the depth found at that pixel
// (features/feature_set.h AttachDepth), as if both images were taken at one instant. They are not:
//  - depth delay: in the TUM RGB-D fr1/fr2 recordings a frame's depth image is up to +-20 ms off
//    its colour image; while the camera turns the depth image saw the scene from elsewhere, and
//    the per-pair odometry error follows |omega| * |delay_i - delay_j| until it is compensated
//    (benchmarks/accuracy/capture_timing_correlation.py; figures:
//    benchmarks/accuracy/results/2026-12-18-figures-from-comments.md);
//  - rolling shutter: each image row is exposed at its own time, spread over the readout time
//    (the session's SensorTiming, core/sensor.h, recorded in the frame index).
// Compensation: with the camera's motion known (from a first odometry pass), the camera at time
// t_frame + tau is C(t_frame) * Exp(tau * xi), xi the body twist (v, w) in the camera's own frame
// per second. A keypoint (x, y) is taken at its colour row's time, its depth is looked up where its
// point appears in the depth image (at that image row's time, delay included), and the point is
// expressed in the camera at the frame time (the colour image's centre row): two fixed-point
// iterations. Frames: camera frames (x right, y down, z forward), metres, seconds.
#pragma once

#include <optional>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"
#include "pipeline/features/feature_set.h"
#include "pipeline/io/frame_index.h"

namespace recon {

// Body twist of a camera: linear velocity of its centre and angular velocity, both in its own
// frame.
struct CameraTwist {
  Eigen::Vector3d v_mps = Eigen::Vector3d::Zero();    // m/s
  Eigen::Vector3d w_radps = Eigen::Vector3d::Zero();  // rad/s
};

// Twist of every pose of a trajectory (world_from_cam at times t_s, increasing) by central
// differences over the neighbours joined by a measured step: link_ok[k] says whether poses k and
// k + 1 are joined by a measured step (not a bridged one; size = poses - 1). A pose with one
// measured neighbour gets the one-sided difference, with none: nullopt.
std::vector<std::optional<CameraTwist>> TwistsFromTrajectory(const std::vector<double>& t_s,
                                                             const std::vector<Rigid3d>& world_from_cam,
                                                             const std::vector<bool>& link_ok);

// The camera at t + dt_s in the camera at t: Exp(dt_s * xi) (rotation exact, translation first
// order).
Rigid3d MotionOver(const CameraTwist& twist, double dt_s);

// Capture times of a frame relative to its timestamp (the colour image's, taken as the time of its
// centre row cy): the depth image's centre row at delay_s, and rolling-shutter readout times
// (top to bottom row) of the two images; 0 = global shutter.
struct DelayModel {
  double delay_s = 0.0;           // depth timestamp - colour timestamp, s
  double colour_readout_s = 0.0;  // s
  double depth_readout_s = 0.0;   // s
};

// Recomputes depth_m and points_cam of the keypoints that have a depth (HasDepth): the keypoint
// is taken at its colour row's time, its depth looked up where the point appears in the depth
// image (at that image row's time), and the point is expressed in the camera at the frame time;
// the keypoint's (x, y) become the point's projection there (what a global shutter would have
// seen), so pixels, depth and point stay consistent for later stages (bundle adjustment). A
// keypoint whose shifted position has no depth in the window loses its depth (depth 0, zero point).
// depth_m: CV_32FC1 metres of the frame's (colour-registered) depth image. Returns the number of
// keypoints resampled.
int ResampleAtCaptureTime(const cv::Mat& depth_m, const Intrinsics& intrinsics, const DepthWindowLookup& lookup,
                          const CameraTwist& twist, const DelayModel& model, FeatureSet* features);

// A session's compensation: the twists of a trajectory (one pose per frame of `frames`, in
// session order; link_ok as in TwistsFromTrajectory) and the frame index's timing (per-frame depth
// timestamps, readout times). Apply loads the frame's depth EXR from frames_dir; thread safe.
class CaptureTimingCompensator {
 public:
  CaptureTimingCompensator(const FrameIndex& index, std::string frames_dir,
                           const std::vector<const FrameEntry*>& frames, const std::vector<Rigid3d>& world_from_cam,
                           const std::vector<bool>& link_ok, int depth_window_px, double min_delay_s);
  // Whether frame `id` has something to compensate: a twist, and a delay of at least min_delay_s
  // or a rolling shutter.
  bool Applies(frame_id_t id) const;
  // Resamples fs (the frame's cached features) in place when Applies(id); returns Applies(id).
  // Throws InputError naming the depth file when it cannot be read.
  bool Apply(frame_id_t id, FeatureSet* fs) const;

 private:
  const FrameIndex& index_;
  std::string frames_dir_;
  DepthWindowLookup lookup_;
  double min_delay_s_;
  std::vector<std::optional<CameraTwist>> twist_by_id_;  // indexed by frame id
};

// Colour/depth capture-time offset compensation (pipeline/registration/capture_timing.h): after a
// first pass, each frame's keypoint points are resampled in its depth image at the pose the
// odometry gives the depth's capture time, and every pair is aligned again. Frames whose depth
// and colour timestamps agree (synthetic, 7-Scenes, Open3D folders) are left as they are.
struct CaptureTimingOptions {
  bool compensate = true;     // resample keypoint depth at the depth image's capture time
  int passes = 1;             // resample-and-realign passes after the first alignment
  double min_delay_s = 5e-4;  // s, frames with a smaller |depth - colour| time offset are left alone
};

template <class V> void Visit(V& v, CaptureTimingOptions& o) {
  v("compensate", o.compensate, "", "resample keypoint depth where the depth image saw it (colour/depth time offset)");
  v("passes", o.passes, "", "resample-and-realign passes after the first alignment", Range(1, 5));
  v("min_delay_s", o.min_delay_s, "s", "frames with a smaller depth-colour time offset are left alone", Min(0));
}

}  // namespace recon
