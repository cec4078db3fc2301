// Field tables of the synthetic options (synthetic.h; config/options.h Visit convention): the
// `synthetic:` section of a job session.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/sources/synthetic.h"

namespace recon {

// The intrinsics as the `camera` section (no distortion: synthetic frames are ideal pinhole images).
struct SyntheticIntrinsicsFields {
  Intrinsics* k;
};
template <class V> void Visit(V& v, SyntheticIntrinsicsFields& c) {
  v("width", c.k->width, "px", "image width", Min(1));
  v("height", c.k->height, "px", "image height", Min(1));
  v("fx", c.k->fx, "px", "focal length x", Positive());
  v("fy", c.k->fy, "px", "focal length y", Positive());
  v("cx", c.k->cx, "px", "principal point x");
  v("cy", c.k->cy, "px", "principal point y");
}
template <class V> void Visit(V& v, SyntheticNoiseOptions& o) {
  v("enabled", o.enabled, "", "add Kinect-like sensor noise (false = exact frames)");
  v("depth_sigma0_m", o.depth_sigma0_m, "m", "sigma0 of the axial depth noise sigma0 + k (z - z0)^2", Min(0));
  v("depth_sigma_k_per_m", o.depth_sigma_k_per_m, "1/m", "k of the axial depth noise model", Min(0));
  v("depth_sigma_z0_m", o.depth_sigma_z0_m, "m", "z0 of the axial depth noise model", Min(0));
  v("depth_quantisation_per_m", o.depth_quantisation_per_m, "1/m", "depth rounded to steps of c z^2; 0 = off", Min(0));
  v("hole_fraction", o.hole_fraction, "", "share of pixels set invalid at random", Range(0, 0.999));
  v("edge_hole_probability", o.edge_hole_probability, "", "probability a depth-discontinuity pixel becomes invalid",
    Range(0, 1));
  v("edge_jump_fraction", o.edge_jump_fraction, "", "neighbour depth jump > this * z marks a discontinuity",
    Positive());
  v("color_sigma", o.color_sigma, "grey levels", "Gaussian colour noise per channel", Min(0));
}
template <class V> void Visit(V& v, SyntheticOptions& o) {
  v("preset", o.preset, "", "camera-to-wall distance: near 0.8 m, middle 1.5 m, far 2.5 m",
    OneOf({"near", "middle", "far"}));
  v("trajectory", o.trajectory, "",
    "stationary, trail (straight line), loop (back to the start) or walk (back and forth, revisits)",
    OneOf({"stationary", "trail", "loop", "walk"}));
  v("num_frames", o.num_frames, "frames", "frames in the session", Min(1));
  SyntheticIntrinsicsFields k{&o.intrinsics};
  v.Section("camera", k, "pinhole camera of the rendering (no distortion)");
  v("step_m", o.step_m, "m", "camera translation between consecutive frames (trail, loop)", Min(0));
  v("step_deg", o.step_deg, "deg", "RMS rotation between consecutive frames (trail, loop)", Min(0));
  v("walk_pass_frames", o.walk_pass_frames, "frames", "frames per pass of the walk before it turns back", Min(2));
  v.Section("noise", o.noise, "sensor noise, all seeded");
  v("seed", o.seed, "", "scene layout, textures, trajectory wobble and noise");
  v("fps", o.fps, "Hz", "frame rate of the timestamps", Positive());
  v("first_timestamp_s", o.first_timestamp_s, "s", "timestamp of frame 0", Min(0));
  v("max_depth_m", o.max_depth_m, "m", "depth beyond is invalid (<= 13: 16-bit PNG at scale 5000)", Range(0.1, 13));
  v("depth_delay_max_s", o.depth_delay_max_s, "s",
    "depth image taken up to this long before/after the colour (per frame, seeded; TUM fr1: ~0.015)", Min(0));
  v("rolling_shutter_readout_s", o.rolling_shutter_readout_s, "s",
    "rolling-shutter readout of both images, top to bottom row (0 = global shutter)", Min(0));
  v("colour_from_depth", o.colour_from_depth, "deg, m",
    "unregistered RGB-D: the colour camera from the depth camera [rx, ry, rz deg, tx, ty, tz m]; the trajectory "
    "and camera are the depth's (empty = registered)");
  v("colour_focal_px", o.colour_focal_px, "px", "unregistered RGB-D: the colour camera's focal length (0 = camera's)",
    Min(0));
}

}  // namespace recon
