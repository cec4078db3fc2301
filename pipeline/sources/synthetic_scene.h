// Procedural ray-cast room for synthetic RGB-D sessions with exact ground truth.
//
// World frame (metres): x to the right along the front wall, y forward (towards the front wall),
// z up. The room is the axis-aligned box [x_min, x_max] x [y_back, 0] x [0, height]: the front
// wall is the plane y = 0, the floor z = 0. Boxes (axis-aligned and rotated) stand on the floor or
// hang on the front wall in front of the camera. Every surface (6 room faces, 6 faces per box)
// carries its own non-repeating procedural texture (multi-octave value noise plus random circles,
// rectangles, polygons, lines and glyphs at scales 1-25 cm), generated once at construction into
// cv::Mat mip chains and sampled trilinearly in surface metres -> texels.
//
// Camera frame: x right, y down, z forward; pinhole without distortion. Depth is z along the
// optical axis in metres (not the ray length).
//
// Thread safety: a constructed scene is immutable; Render, Intersect and DistanceToSurface are
// const and may be called concurrently from any number of threads.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/core/camera.h"
#include "pipeline/core/types.h"

namespace recon {

struct SyntheticSceneOptions {
  uint64_t seed = 1;             // drives box layout and every texture
  double wall_distance_m = 1.5;  // camera-to-front-wall distance the scene is dressed for, m (box sizes scale with it)
  double camera_height_m = 1.3;  // nominal camera height above the floor, m
  double camera_x_min_m = -0.5;  // lateral range of camera centres the scene must cover, m (world x)
  double camera_x_max_m = 0.5;
  double camera_z_min_m = 1.3;  // vertical range of camera centres, m (world z)
  double camera_z_max_m = 1.3;
  double room_height_m = 2.7;  // floor-to-ceiling, m
  double texel_m = 0.0025;     // texel edge on the front wall and the boxes, m
  double far_texel_m = 0.004;  // texel edge on floor, ceiling, side and back walls, m
  // Throws ConfigError("...", "synthetic.scene.<field>") naming the violated constraint.
  void Check() const;
};

// A box: p_world = center + world_from_box * p_box, p_box in [-half_extent, +half_extent].
struct SyntheticBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();              // world, m
  Eigen::Matrix3d world_from_box = Eigen::Matrix3d::Identity();  // rotation
  Eigen::Vector3d half_extent = Eigen::Vector3d::Constant(0.1);  // m
};

struct SyntheticRayHit {
  double t = 0.0;                                    // ray parameter: point = origin + t * dir
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // world, m
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // world, unit, facing the ray origin's side
  int surface = -1;                                  // 0..5 room faces, 6 + 6 * box + face for box faces
};

class SyntheticScene {
 public:
  // Builds geometry and textures (about 0.1-0.5 s; textures are generated in parallel with
  // OpenMP, identical for any thread count). Throws ConfigError on invalid options.
  explicit SyntheticScene(const SyntheticSceneOptions& opts);

  // Renders a pinhole view. color_bgr8: CV_8UC3 BGR; depth_m32f: CV_32FC1 depth along the optical
  // axis, m, 0 where the nearest surface is farther than max_depth_m (its colour is still drawn).
  // Single-threaded (parallelise over frames). Throws ConfigError if K has distortion or a
  // non-positive size/focal length, InputError if the camera centre is outside the room.
  // Rows [row_begin, row_end) only (row_end < 0: to the last row); the others keep what the images
  // held (a rolling shutter renders each row at its own pose into the same images).
  void Render(const Rigid3d& world_from_cam, const Intrinsics& K, cv::Mat* color_bgr8, cv::Mat* depth_m32f,
              double max_depth_m = 10.0, int row_begin = 0, int row_end = -1) const;

  // Nearest intersection of the ray origin + t * dir (dir need not be unit) with t in (0, max_t].
  // Works for origins inside or outside the room. Returns false if nothing is hit.
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double max_t, SyntheticRayHit* hit) const;

  // Unsigned distance (m) from a world point to the nearest scene surface: room faces and every
  // box face (including box faces hidden inside a wall or another box).
  double DistanceToSurface(const Eigen::Vector3d& p_world) const;

  const SyntheticSceneOptions& options() const { return opts_; }
  const Eigen::Vector3d& room_min() const { return room_min_; }  // world AABB of the room, m
  const Eigen::Vector3d& room_max() const { return room_max_; }
  const std::vector<SyntheticBox>& boxes() const { return boxes_; }
  size_t texture_bytes() const;  // memory held by all texture mip chains

 private:
  struct Texture {
    std::vector<cv::Mat> levels;  // CV_8UC3 mip chain, level 0 first
    float inv_texel = 0.0f;       // texels per metre at level 0
    int shade_q8 = 256;           // lambertian factor of the face (fixed light) in 1/256, colour multiplier
  };
  struct SurfacePlan;                                        // per surface: what its texture is made from (.cc)
  std::vector<SurfacePlan> PlanSurfaces() const;             // from the room and boxes_
  void BuildTextures(const std::vector<SurfacePlan>& plan);  // fills textures_
  void SampleColor(int surface, double u_m, double v_m, float footprint_m, uint8_t* bgr) const;

  SyntheticSceneOptions opts_;
  Eigen::Vector3d room_min_, room_max_;
  std::vector<SyntheticBox> boxes_;
  std::vector<Texture> textures_;  // one per surface (same numbering as SyntheticRayHit::surface)
};

}  // namespace recon
