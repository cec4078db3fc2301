// Stage extract_frames: a recorded (or synthetic) session -> 10_frames/.
//
// Artifacts (in <workspace>/<session>/10_frames/):
//   frames.idx        binary frame index (pipeline/io/frame_index.h): ids, timestamps, status,
//                     reference poses, file names, content digests
//   frames.tsv        the same as text: id, timestamp_s, status, colour, depth, median depth,
//                     valid depth pixels, depth_delay_ms (depth minus colour timestamp)
//   color/NNNNNN.png  8-bit BGR colour, undistorted when the camera has distortion
//   depth/NNNNNN.exr  float32 depth in metres along the optical axis, 0 = invalid, registered
//                     to colour, undistorted with the same map (nearest neighbour)
//   intrinsics.yaml   fx fy cx cy width height of the extracted images (distortion removed)
//   reference.tum     ground-truth world_from_cam per frame (TUM text) when the source has it
//   manifest.yaml     written last
// Frames that cannot be read are recorded with a reason code (frames.tsv, manifest failures);
// the stage fails when their share exceeds max_failed_fraction. Parallel over frames (OpenMP),
// output identical for any thread count.
#pragma once

#include <string>

#include "pipeline/config/options.h"
#include "pipeline/stage/stage.h"

namespace recon {

enum class UndistortMode : uint8_t {
  kAuto = 0,  // when the camera has distortion
  kOn = 1,
  kOff = 2,
};
inline Choices<UndistortMode> UndistortChoices() {
  return Choices<UndistortMode>(
      {{"auto", UndistortMode::kAuto}, {"on", UndistortMode::kOn}, {"off", UndistortMode::kOff}});
}

struct ExtractFramesOptions {
  int max_frames = 0;                              // frames, stop after this many selected frames (0 = all)
  double min_depth_m = 0.1;                        // m, depth below is set invalid (0)
  double max_depth_m = 8.0;                        // m, depth above is set invalid (0)
  UndistortMode undistort = UndistortMode::kAuto;  // colour and depth
  double association_max_dt_s = 0.02;              // s, TUM rgb<->depth and frame<->ground-truth tolerance
  double max_failed_fraction = 0.1;                // share of unreadable frames above which the stage fails
  int png_compression = 1;                         // 0..9, deflate level of the colour PNGs (0 = stored)
  int exr_compression = 1;                         // 0..9, deflate level of the depth EXRs (0 = stored)
  void Check() const;
};
template <class V> void Visit(V& v, ExtractFramesOptions& o) {
  v("max_frames", o.max_frames, "frames", "stop after this many selected frames (0 = all)", Min(0));
  v("min_depth_m", o.min_depth_m, "m", "depth below this is set invalid (0)", Min(0));
  v("max_depth_m", o.max_depth_m, "m", "depth above this is set invalid (0)", Positive());
  v("undistort", o.undistort, "", "undistort colour and depth: auto (when the camera has distortion), on, off",
    UndistortChoices());
  v("association_max_dt_s", o.association_max_dt_s, "s", "TUM rgb/depth and ground-truth association tolerance",
    Positive());
  v("max_failed_fraction", o.max_failed_fraction, "", "share of unreadable frames above which the stage fails",
    Range(0, 1));
  v("png_compression", o.png_compression, "", "deflate level 0..9 of the colour PNGs (0 = stored)", Range(0, 9));
  v("exr_compression", o.exr_compression, "", "deflate level 0..9 of the depth EXRs (0 = stored)", Range(0, 9));
}

// Binds stages.extract_frames of the job (throws ConfigError).
ExtractFramesOptions ExtractFramesOptionsFromJob(const JobSpec& job);
const StageDef& ExtractFramesStage();

}  // namespace recon
