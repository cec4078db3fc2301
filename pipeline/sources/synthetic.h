// Synthetic RGB-D sessions with exact ground truth: a seeded procedural room (synthetic_scene.h),
// a camera trajectory, optional Kinect-like noise, and a writer producing a TUM-layout folder
// that OpenTumFolder (frame_source.h) reads back.
//
// Presets reproduce the three scenes of seed 000: the camera faces a textured front wall dressed
// with boxes at ~0.8 m ("near"), ~1.5 m ("middle") or ~2.5 m ("far"); rendered median depths are
// close to those values. Trajectories (world_from_cam, camera-to-world, metres):
//  - "stationary": every frame at the preset pose (camera level, looking at the wall).
//  - "trail":      a straight line parallel to the wall (world +x), step_m per frame, centred on
//                  the preset pose, with a smooth yaw/pitch/roll wobble whose RMS rotation between
//                  consecutive frames is step_deg.
//  - "loop":       a circle of circumference num_frames * step_m in the plane parallel to the wall
//                  around the preset pose, looking at the wall point in front of its centre, plus a
//                  wobble that is periodic over the loop; frame i is at angle 2 pi i / num_frames,
//                  so the last frame is one step before the first (loop closure pair (N-1, 0)).
//  - "walk":       back and forth parallel to the wall (world +x) in passes of walk_pass_frames
//                  frames (step_m per frame), every second pair of passes kWalkLaneOffsetM
//                  farther from the wall, with the trail's wobble: a session of any length that
//                  keeps revisiting the same places (the scaling benchmark's trajectory).
// Determinism: everything derives from SyntheticOptions::seed; frame k's noise is seeded by
// SyntheticFrameSeed(seed, k), so any frame can be regenerated alone, for any thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/frame.h"
#include "pipeline/core/types.h"
#include "pipeline/sources/synthetic_scene.h"

namespace recon {

// Kinect-like sensor noise. Off unless enabled; the other defaults then give a Kinect v1-like
// sensor: axial depth noise sigma(z) = sigma0 + k (z - z0)^2 with sigma0 = 0.0012 m,
// k = 0.0019 1/m, z0 = 0.4 m (Nguyen, Izadi, Lovell, 3DIMPVT 2012, fitted for 10-60 deg incidence),
// 0.5 % random holes, holes at half of the depth-discontinuity pixels and colour noise of 2 grey
// levels. Disparity quantisation is optional (off: Nguyen's sigma already contains it); Kinect v1
// is about c = 0.00285 1/m (depth step 2.85 mm * z^2, Khoshelham & Elberink 2012).
struct SyntheticNoiseOptions {
  bool enabled = false;                   // master switch; false = exact, noise-free frames
  double depth_sigma0_m = 0.0012;         // sigma0 of the axial model, m
  double depth_sigma_k_per_m = 0.0019;    // k of the axial model, 1/m
  double depth_sigma_z0_m = 0.4;          // z0 of the axial model, m
  double depth_quantisation_per_m = 0.0;  // c: depth rounded to steps of c z^2 (1/z uniform), 1/m; 0 = off
  double hole_fraction = 0.005;           // fraction of pixels set to depth 0 at random, [0, 1)
  double edge_hole_probability = 0.5;     // probability that a depth-discontinuity pixel becomes 0, [0, 1]
  double edge_jump_fraction = 0.04;       // a 4-neighbour depth difference > this * z marks a discontinuity
  double color_sigma = 2.0;               // Gaussian colour noise per channel, grey levels (0..255 scale)
  // Throws ConfigError("...", "synthetic.noise.<field>").
  void Check() const;
};

constexpr double kWalkLaneOffsetM = 0.15;  // m, the walk's second lane's extra distance from the wall

struct SyntheticOptions {
  std::string preset = "middle";      // "near" (0.8 m), "middle" (1.5 m), "far" (2.5 m): camera-to-wall distance
  std::string trajectory = "trail";   // "stationary" | "trail" | "loop" | "walk"
  int num_frames = 60;                // frames in the session, >= 1
  Intrinsics intrinsics;              // pinhole, no distortion (default 640x480, 525, 525, 319.5, 239.5)
  double step_m = 0.015;              // camera translation between consecutive frames, m (trail, loop)
  double step_deg = 0.75;             // RMS rotation between consecutive frames from the wobble, deg (trail, loop)
  int walk_pass_frames = 300;         // frames per pass of the walk (it turns back after each), >= 2
  SyntheticNoiseOptions noise;        // sensor noise (off by default)
  uint64_t seed = 1;                  // scene layout, textures, wobble phases and noise
  double fps = 30.0;                  // frame rate for timestamps, Hz
  double first_timestamp_s = 1000.0;  // timestamp of frame 0, s
  double max_depth_m = 10.0;          // depth beyond this is 0 (invalid), m; <= 13 (16-bit PNG at scale 5000)
  // Colour/depth capture-time offset, as TUM's fr1/fr2 Kinect has: each frame's depth image is
  // rendered at the pose the camera has depth_delay s after the colour image, the delay drawn
  // uniformly in [-depth_delay_max_s, depth_delay_max_s] per frame (seeded; SyntheticDepthDelayS),
  // and the depth timestamp is the colour's plus that delay. The camera moves between frame poses
  // linearly (rotation by slerp). 0 = colour and depth at one instant. s, in [0, 0.5 / fps].
  double depth_delay_max_s = 0.0;
  // Rolling shutter of both images (the Kinect v1 exposes colour and IR row by row): row v is
  // rendered at the pose the camera has rolling_shutter_readout_s * (v - cy) / height after the
  // image's time (its centre row), as core/sensor.h SensorTiming models it. 0 = global shutter. s.
  double rolling_shutter_readout_s = 0.0;
  // Unregistered RGB-D (a Kinect's raw colour and IR cameras, as 7-Scenes stores them): the trajectory,
  // the ground truth and `intrinsics` are the depth camera's; the colour image is rendered by a second
  // camera at colour_from_depth = [rx, ry, rz (deg, applied as Rz Ry Rx), tx, ty, tz (m)] (p_colour =
  // R p_depth + t) with the focal length colour_focal_px (0 = the depth's) and the same principal point.
  // Empty = registered (default). Global shutter only (the rolling shutter is not applied to that camera).
  std::vector<double> colour_from_depth;
  double colour_focal_px = 0.0;
  // Throws ConfigError("...", "synthetic.<field>") naming the violated constraint and the value.
  void Check() const;
};

// Nominal camera-to-wall distance of a preset, m; throws ConfigError for an unknown name.
double SyntheticPresetDistanceM(const std::string& preset);

// Seed of frame `index`'s noise: a 64-bit hash of (session seed, index).
uint64_t SyntheticFrameSeed(uint64_t session_seed, int index);

// colour_from_depth of the options as a 4x4 (identity when empty).
Eigen::Matrix4d SyntheticColourFromDepth(const SyntheticOptions& opts);

// Frame timestamp: first_timestamp_s + index / fps, rounded to whole microseconds (the 6 decimals
// the TUM files carry), so seconds and nanoseconds agree with what a reader parses back.
double SyntheticTimestampS(const SyntheticOptions& opts, int index);
timestamp_ns_t SyntheticTimestampNs(const SyntheticOptions& opts, int index);

// Camera poses world_from_cam of all frames (cheap; no scene is built). Calls opts.Check().
std::vector<Rigid3d> MakeTrajectory(const SyntheticOptions& opts);

// Depth delay of frame `index` (depth minus colour time), s, rounded to whole microseconds; 0 when
// opts.depth_delay_max_s is 0.
double SyntheticDepthDelayS(const SyntheticOptions& opts, int index);

// Scene options that cover the trajectory of opts (room size, dressing distance, texel size).
SyntheticSceneOptions MakeSceneOptions(const SyntheticOptions& opts);

// Adds noise in place: depth (CV_32FC1, m, 0 = invalid) and colour (CV_8UC3); either may be null.
// Deterministic in (noise, frame_seed); depth and colour use independent streams.
// Does nothing when !noise.enabled.
void ApplySyntheticNoise(const SyntheticNoiseOptions& noise, uint64_t frame_seed, cv::Mat* color_bgr8,
                         cv::Mat* depth_m32f);

// A session: scene + trajectory built once; frames rendered on demand. Immutable after
// construction, so all const members are thread safe.
class SyntheticSession {
 public:
  // Checks opts (ConfigError) and builds the scene (~0.1-0.5 s).
  explicit SyntheticSession(const SyntheticOptions& opts);

  const SyntheticOptions& options() const { return opts_; }
  const SyntheticScene& scene() const { return *scene_; }
  const std::vector<Rigid3d>& trajectory() const { return trajectory_; }  // world_from_cam per frame
  int num_frames() const { return opts_.num_frames; }

  // Frame `index` in [0, num_frames): colour CV_8UC3 BGR, depth CV_32FC1 metres (0 = invalid), with
  // the session's noise when enabled. Identical bytes every call. RECON_CHECK on a bad index.
  void RenderFrame(int index, cv::Mat* color_bgr8, cv::Mat* depth_m32f) const;
  // The same as a Frame (id = index, source timestamp, intrinsics, world_from_cam = ground truth).
  Frame MakeFrame(int index) const;

 private:
  void RenderAt(int index, double delay_s, cv::Mat* color_bgr8, cv::Mat* depth_m32f) const;
  void RenderColourCamera(int index, cv::Mat* color_bgr8) const;  // colour_from_depth set
  SyntheticOptions opts_;
  std::unique_ptr<SyntheticScene> scene_;
  std::vector<Rigid3d> trajectory_;
};

// Renders one frame of the session opts without the others (builds the scene: prefer
// SyntheticSession when rendering several frames). Bytes equal SyntheticSession::RenderFrame.
void RenderFrame(const SyntheticOptions& opts, int index, cv::Mat* color_bgr8, cv::Mat* depth_m32f);

// Revision of the renderer: part of SyntheticOptionsText, so a folder rendered by an older renderer
// is re-rendered. Bump it whenever the bytes rendered for the same options change.
constexpr int kSyntheticRendererRevision = 2;

// Canonical text of every option (key = value lines, doubles with 17 digits) and the renderer
// revision; stored in the written folder as synthetic_options.txt and usable as a config digest.
std::string SyntheticOptionsText(const SyntheticOptions& opts);

// Writes a TUM-layout folder:
//   rgb/<stamp>.png (8-bit BGR), depth/<stamp>.png (16-bit, 5000 units per metre, 0 = invalid),
//   rgb.txt, depth.txt ("timestamp filename"), associations.txt ("rgb_ts rgb/.. depth_ts depth/.."),
//   groundtruth.txt ("timestamp tx ty tz qx qy qz qw", camera-to-world, quaternion scalar last),
//   intrinsics.txt ("# fx fy cx cy width height" then one line), synthetic_options.txt.
// Stamps are "%.6f" seconds; rgb and depth of a frame share the stamp. Frames are rendered in
// parallel (OpenMP), with output identical for any thread count. The folder is built under a
// temporary sibling name and renamed into place when complete, so a folder named dir is always
// complete. If dir already holds a folder written with identical options, nothing is done; if it
// holds a synthetic folder with other options, it is replaced; if it is an empty folder it is
// used; any other existing dir throws InputError (never deletes what it did not write).
// Throws ConfigError on bad options, InputError on I/O failure.
void WriteSyntheticTumFolder(const SyntheticOptions& opts, const std::string& dir);

}  // namespace recon
