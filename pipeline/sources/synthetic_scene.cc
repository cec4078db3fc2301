#include "pipeline/sources/synthetic_scene.h"
#include "pipeline/core/seed.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"

namespace recon {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Texture axes of a face normal to axis i: u (columns) along kTexU[i], v (rows) along kTexV[i].
// Walls get u = x or y (horizontal) so image rows walk along texture rows (cache friendly).
constexpr int kTexU[3] = {1, 0, 0};
constexpr int kTexV[3] = {2, 2, 1};

// Piecewise-linear log2 (exact at powers of two, error < 0.09): enough to pick a mip level.
inline float FastLog2(float x) {
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof(bits));
  const int e = int((bits >> 23) & 255u) - 127;
  bits = (bits & 0x007FFFFFu) | 0x3F800000u;
  float m;
  std::memcpy(&m, &bits, sizeof(m));
  return float(e) + (m - 1.0f);
}

// Unsigned distance from a point (in the box frame) to the surface of [-h, h].
double DistanceToBoxSurface(const Eigen::Vector3d& p, const Eigen::Vector3d& h) {
  const Eigen::Vector3d q = p.cwiseAbs() - h;
  const double outside = q.cwiseMax(0.0).norm();
  if (outside > 0.0) return outside;
  return -q.maxCoeff();
}

// Slab test of the ray o + t d against [lo, hi]; returns entry/exit parameters and the entry axis.
bool Slab(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
          double* t_near, double* t_far, int* near_axis, int* far_axis) {
  double tn = -kInf, tf = kInf;
  int an = -1, af = -1;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) {
      if (o[i] < lo[i] || o[i] > hi[i]) return false;
      continue;
    }
    const double inv = 1.0 / d[i];
    double t1 = (lo[i] - o[i]) * inv, t2 = (hi[i] - o[i]) * inv;
    if (t1 > t2) std::swap(t1, t2);
    if (t1 > tn) tn = t1, an = i;
    if (t2 < tf) tf = t2, af = i;
  }
  if (tn > tf) return false;
  *t_near = tn, *t_far = tf, *near_axis = an, *far_axis = af;
  return true;
}

using TextureRng = std::mt19937_64;
using TextureUniform = std::uniform_real_distribution<float>;

// Value noise, accumulated on a grid of ~1 cm cells (coarsest octave 50 cm, finest >= 3 cells)
// and upsampled once to cols x rows: the fine detail comes from the shapes drawn on top.
cv::Mat ValueNoise(int cols, int rows, double texel_m, TextureRng& rng, TextureUniform& uni) {
  auto U = [&](double a, double b) { return a + (b - a) * uni(rng); };
  const int f = std::max(1, int(0.01 / texel_m));
  const int lw = cols / f + 2, lh = rows / f + 2;
  const double low_texel = texel_m * f;
  cv::Mat img(lh, lw, CV_32FC3);
  const cv::Vec3f base(float(U(50, 190)), float(U(50, 190)), float(U(50, 190)));
  img.setTo(cv::Scalar(base[0], base[1], base[2]));
  cv::Mat grid, up;
  for (double lambda = 0.5; lambda >= 3.0 * low_texel; lambda *= 0.5) {
    const int gw = int(lw * low_texel / lambda) + 3, gh = int(lh * low_texel / lambda) + 3;
    grid.create(gh, gw, CV_32FC3);
    for (int r = 0; r < gh; ++r)
      for (int c = 0; c < gw; ++c) {
        const float lum = float(U(-1, 1));
        grid.at<cv::Vec3f>(r, c) =
            cv::Vec3f(lum + 0.4f * float(U(-1, 1)), lum + 0.4f * float(U(-1, 1)), lum + 0.4f * float(U(-1, 1)));
      }
    cv::resize(grid, up, cv::Size(lw, lh), 0, 0, cv::INTER_CUBIC);
    cv::scaleAdd(up, 34.0 * std::pow(lambda / 0.5, 0.3), img, img);
  }
  cv::Mat low8, out;
  img.convertTo(low8, CV_8UC3);
  if (f == 1) {
    out = low8(cv::Rect(0, 0, cols, rows)).clone();
  } else {
    cv::resize(low8, up, cv::Size(lw * f, lh * f), 0, 0, cv::INTER_LINEAR);
    out = up(cv::Rect(0, 0, cols, rows)).clone();
  }
  return out;
}

// One random shape of scale s (m) onto out: a disc, ring, rectangle, polygon, line or glyphs.
void DrawRandomShape(double s, double texel_m, TextureRng& rng, TextureUniform& uni, cv::Mat* out_image) {
  auto U = [&](double a, double b) { return a + (b - a) * uni(rng); };
  static const char kGlyphs[] = "ABCDEFGHKLMNPRSTUVWXYZ0123456789#%&@";
  cv::Mat& out = *out_image;
  const int cols = out.cols, rows = out.rows;
  const double size_px = s * U(0.5, 1.0) / texel_m;
  const cv::Point2d c(U(-size_px, cols + size_px), U(-size_px, rows + size_px));
  const double k = uni(rng) < 0.5 ? U(0.05, 0.45) : U(0.6, 1.0);
  const cv::Scalar col(255 * k * U(0.2, 1), 255 * k * U(0.2, 1), 255 * k * U(0.2, 1));
  const int type = int(uni(rng) * 6.0f);
  const double angle = U(0, 2 * M_PI);
  switch (type) {
    case 0:
      cv::circle(out, c, std::max(1, int(size_px / 2)), col, cv::FILLED, cv::LINE_AA);
      break;
    case 1:
      cv::circle(out, c, std::max(1, int(size_px / 2)), col, std::max(1, int(size_px / 8)), cv::LINE_AA);
      break;
    case 2: {
      const cv::RotatedRect rr(cv::Point2f(float(c.x), float(c.y)),
                               cv::Size2f(float(size_px), float(size_px * U(0.3, 1.0))), float(angle * 57.3));
      cv::Point2f p4[4];
      rr.points(p4);
      cv::Point pts[4];
      for (int j = 0; j < 4; ++j) pts[j] = cv::Point(int(std::lround(p4[j].x)), int(std::lround(p4[j].y)));
      cv::fillConvexPoly(out, pts, 4, col, cv::LINE_AA);
      break;
    }
    case 3: {
      const int nv = 3 + int(uni(rng) * 3.0f);
      cv::Point pts[6];
      for (int j = 0; j < nv; ++j) {
        const double a = angle + 2 * M_PI * (j + U(-0.3, 0.3)) / nv, r = 0.5 * size_px * U(0.4, 1.0);
        pts[j] = cv::Point(int(std::lround(c.x + r * std::cos(a))), int(std::lround(c.y + r * std::sin(a))));
      }
      const cv::Point* pp = pts;
      cv::fillPoly(out, &pp, &nv, 1, col, cv::LINE_AA);
      break;
    }
    case 4: {
      const cv::Point2d d(std::cos(angle) * size_px, std::sin(angle) * size_px);
      cv::line(out, c - d, c + d, col, std::max(1, int(size_px / 7)), cv::LINE_AA);
      break;
    }
    default: {
      char text[4] = {0, 0, 0, 0};
      const int nc = 1 + int(uni(rng) * 3.0f);
      for (int j = 0; j < nc; ++j) text[j] = kGlyphs[size_t(uni(rng) * (sizeof(kGlyphs) - 1)) % (sizeof(kGlyphs) - 1)];
      cv::putText(out, text, c, cv::FONT_HERSHEY_SIMPLEX, size_px / 22.0, col, std::max(1, int(size_px / 10)),
                  cv::LINE_AA);
      break;
    }
  }
}

// One procedural, non-repeating texture: multi-octave value noise plus random shapes at scales
// from 25 cm down to a few texels, drawn large first so fine detail stays on top.
cv::Mat GenerateTexture(int cols, int rows, double texel_m, uint64_t seed) {
  TextureRng rng(seed);
  TextureUniform uni(0.0f, 1.0f);
  cv::Mat out = ValueNoise(cols, rows, texel_m, rng, uni);
  const double area_m2 = double(cols) * rows * texel_m * texel_m;
  for (double s = 0.25; s >= 5.0 * texel_m; s *= 0.5) {
    const int n = int(std::lround(0.22 * area_m2 / (s * s)));
    for (int i = 0; i < n; ++i) DrawRandomShape(s, texel_m, rng, uni, &out);
  }
  return out;
}

// Bilinear fetch in 8-bit fixed point (weights in 1/256): out = colour * 256. Integer arithmetic
// keeps the fetch cheap and bit-exact on every platform.
inline void Bilinear(const cv::Mat& m, float x, float y, int* out) {
  x = std::min(std::max(x, 0.0f), float(m.cols) - 1.001f);
  y = std::min(std::max(y, 0.0f), float(m.rows) - 1.001f);
  const int x0 = int(x), y0 = int(y);
  const int wx = int((x - float(x0)) * 256.0f), wy = int((y - float(y0)) * 256.0f);
  const uint8_t* r0 = m.ptr<uint8_t>(y0) + 3 * x0;
  const uint8_t* r1 = r0 + m.step[0];
  for (int c = 0; c < 3; ++c) {
    const int top = (int(r0[c]) << 8) + (int(r0[3 + c]) - int(r0[c])) * wx;
    const int bot = (int(r1[c]) << 8) + (int(r1[3 + c]) - int(r1[c])) * wx;
    out[c] = ((top << 8) + (bot - top) * wy + 128) >> 8;
  }
}

// Per-frame data of one box: ray origin and direction coefficients in the box frame,
// d_box(u, v) = du * u + dv * v + d0, plus its conservative screen rectangle.
struct FrameBox {
  Eigen::Vector3d o, du, dv, d0, h;
  int u0, u1, v0, v1;
  int index;
};

using SceneRng = std::mt19937_64;
using SceneUniform = std::uniform_real_distribution<double>;

// World x and z range over which boxes are placed: the band the cameras see.
struct BoxBand {
  double x0, x1, z0, z1;
};

// Wall-mounted boxes over the band; they protrude at most ~0.32 d from the front wall.
void AddWallBoxes(const BoxBand& band, double d, SceneRng& rng, SceneUniform& uni, std::vector<SyntheticBox>* boxes) {
  auto U = [&](double a, double b) { return a + (b - a) * uni(rng); };
  const double bx0 = band.x0, bx1 = band.x1, bz0 = band.z0, bz1 = band.z1;
  const int n_wall = std::clamp(int(std::lround(0.35 * (bx1 - bx0) * (bz1 - bz0) / (0.075 * d * d))), 4, 400);
  for (int i = 0; i < n_wall; ++i) {
    SyntheticBox b;
    b.half_extent = 0.5 * d * Eigen::Vector3d(U(0.12, 0.40), U(0.06, 0.28), U(0.12, 0.40));
    const double kind = U(0, 1);
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    if (kind > 0.85) {
      R = (Eigen::AngleAxisd(U(-0.7, 0.7), Eigen::Vector3d::UnitZ()) *
           Eigen::AngleAxisd(U(-0.35, 0.35), Eigen::Vector3d::UnitX()) *
           Eigen::AngleAxisd(U(-0.35, 0.35), Eigen::Vector3d::UnitY()))
              .toRotationMatrix();
    } else if (kind > 0.55) {
      const double yaw = (uni(rng) < 0.5 ? -1 : 1) * U(0.17, 0.7);
      R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    }
    b.world_from_box = R;
    const double ext_y = R.row(1).cwiseAbs().dot(b.half_extent);
    double cy = -0.7 * ext_y;
    if (cy - ext_y < -0.32 * d) cy = -0.32 * d + ext_y;
    b.center = Eigen::Vector3d(U(bx0, bx1), cy, U(bz0, bz1));
    boxes->push_back(b);
  }
}

// Free-standing floor boxes in front of the wall (parallax and occlusions).
void AddFloorBoxes(const BoxBand& band, double d, SceneRng& rng, SceneUniform& uni, std::vector<SyntheticBox>* boxes) {
  auto U = [&](double a, double b) { return a + (b - a) * uni(rng); };
  const double bx0 = band.x0, bx1 = band.x1;
  const int n_floor = std::max(2, int(std::lround((bx1 - bx0) / (0.9 * d))));
  for (int i = 0; i < n_floor; ++i) {
    SyntheticBox b;
    b.half_extent = 0.5 * Eigen::Vector3d(d * U(0.2, 0.45), d * U(0.15, 0.35), std::min(1.4, d * U(0.3, 0.7)));
    const double yaw = uni(rng) < 0.5 ? 0.0 : U(-0.8, 0.8);
    b.world_from_box = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const double ext_y = b.world_from_box.row(1).cwiseAbs().dot(b.half_extent);
    double cy = U(-0.55 * d, -0.2 * d);
    if (cy - ext_y < -0.7 * d) cy = -0.7 * d + ext_y;
    b.center = Eigen::Vector3d(U(bx0, bx1), cy, b.half_extent.z());
    boxes->push_back(b);
  }
}

// True when box face (axis, positive) lies flush with or behind the front wall, or under the floor.
bool BoxFaceHidden(const SyntheticBox& b, int axis, bool positive, const Eigen::Vector3d& room_min,
                   const Eigen::Vector3d& room_max) {
  const int u = kTexU[axis], v = kTexV[axis];
  bool behind_wall = true, under_floor = true;
  for (int corner = 0; corner < 4; ++corner) {
    Eigen::Vector3d pb = Eigen::Vector3d::Zero();
    pb[axis] = (positive ? 1.0 : -1.0) * b.half_extent[axis];
    pb[u] = (corner & 1 ? 1.0 : -1.0) * b.half_extent[u];
    pb[v] = (corner & 2 ? 1.0 : -1.0) * b.half_extent[v];
    const Eigen::Vector3d pw = b.center + b.world_from_box * pb;
    behind_wall &= pw.y() >= room_max.y() - 1e-9;
    under_floor &= pw.z() <= room_min.z() + 1e-9;
  }
  return behind_wall || under_floor;
}

// Per-frame data of every box in front of the camera (world ray d(u, v) = du * u + dv * v + d0,
// camera centre c, camera rotation R), with conservative screen rectangles; boxes wholly behind
// the camera or off screen are left out.
std::vector<FrameBox> FrameBoxes(const std::vector<SyntheticBox>& boxes, const Eigen::Matrix3d& R,
                                 const Eigen::Vector3d& c, const Eigen::Vector3d& du, const Eigen::Vector3d& dv,
                                 const Eigen::Vector3d& d0, const Intrinsics& K) {
  const int W = K.width, H = K.height;
  std::vector<FrameBox> fboxes;
  fboxes.reserve(boxes.size());
  for (size_t k = 0; k < boxes.size(); ++k) {
    const SyntheticBox& b = boxes[k];
    const Eigen::Matrix3d Rt = b.world_from_box.transpose();
    FrameBox f;
    f.o = Rt * (c - b.center);
    f.du = Rt * du, f.dv = Rt * dv, f.d0 = Rt * d0, f.h = b.half_extent;
    f.index = int(k);
    bool behind_all = true, any_behind = false;
    double umin = kInf, umax = -kInf, vmin = kInf, vmax = -kInf;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d pb((corner & 1 ? 1 : -1) * b.half_extent.x(), (corner & 2 ? 1 : -1) * b.half_extent.y(),
                               (corner & 4 ? 1 : -1) * b.half_extent.z());
      const Eigen::Vector3d pc = R.transpose() * (b.center + b.world_from_box * pb - c);
      if (pc.z() > 1e-3) {
        behind_all = false;
        const double u = K.fx * pc.x() / pc.z() + K.cx, v = K.fy * pc.y() / pc.z() + K.cy;
        umin = std::min(umin, u), umax = std::max(umax, u), vmin = std::min(vmin, v), vmax = std::max(vmax, v);
      } else {
        any_behind = true;
      }
    }
    if (behind_all) continue;
    if (any_behind) {
      f.u0 = 0, f.u1 = W - 1, f.v0 = 0, f.v1 = H - 1;
    } else {
      if (umax < -1.0 || vmax < -1.0 || umin > W || vmin > H) continue;
      f.u0 = std::max(0, int(std::floor(umin)) - 1), f.u1 = std::min(W - 1, int(std::ceil(umax)) + 1);
      f.v0 = std::max(0, int(std::floor(vmin)) - 1), f.v1 = std::min(H - 1, int(std::ceil(vmax)) + 1);
    }
    fboxes.push_back(f);
  }
  return fboxes;
}

// The boxes whose screen rectangle covers one image row, with their row ray bases
// base[k] = dv * v + d0 in box k's frame.
struct RowBoxes {
  std::vector<const FrameBox*> boxes;
  std::vector<Eigen::Vector3d> base;
};

// Nearest hit of one pixel's ray: ray parameter t (= depth), face axis and side, and the box
// (index into RowBoxes, -1 for a room face).
struct PixelHit {
  double t = kInf;
  int axis = 0;
  bool pos = false;
  int box = -1;
};

// Room: the camera at c is inside, so the ray d leaves through the nearest exit face.
inline PixelHit RoomExit(const Eigen::Vector3d& c, const Eigen::Vector3d& d, const Eigen::Vector3d& rmin,
                         const Eigen::Vector3d& rmax) {
  PixelHit hit;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) continue;
    const bool pos = d[i] > 0.0;
    const double t = ((pos ? rmax[i] : rmin[i]) - c[i]) / d[i];
    if (t < hit.t) hit.t = t, hit.axis = i, hit.pos = pos;
  }
  return hit;
}

// Replaces *hit by the nearest box entry of pixel column u of the row, if nearer.
inline void NearestBoxEntry(const RowBoxes& row, int u, PixelHit* hit) {
  for (size_t k = 0; k < row.boxes.size(); ++k) {
    const FrameBox& f = *row.boxes[k];
    if (u < f.u0 || u > f.u1) continue;
    const Eigen::Vector3d db = row.base[k] + f.du * double(u);
    double tn = -kInf, tf = kInf;
    int an = 0;
    for (int i = 0; i < 3; ++i) {
      const double inv = 1.0 / db[i];
      double t1 = (-f.h[i] - f.o[i]) * inv, t2 = (f.h[i] - f.o[i]) * inv;
      if (t1 > t2) std::swap(t1, t2);
      if (t1 > tn) tn = t1, an = i;
      if (t2 < tf) tf = t2;
    }
    if (tn <= tf && tn > 0.0 && tn < hit->t) {
      hit->t = tn, hit->axis = an, hit->box = int(k);
      hit->pos = db[an] < 0.0;  // entering through the +h face when travelling towards -axis
    }
  }
}

}  // namespace

void SyntheticSceneOptions::Check() const {
  Require(wall_distance_m >= 0.3 && wall_distance_m <= 8.0, "wall_distance_m", "in [0.3, 8] m", wall_distance_m);
  Require(camera_height_m > 0.1 && camera_height_m < room_height_m - 0.1, "camera_height_m",
          "in (0.1, room_height_m - 0.1) m", camera_height_m);
  Require(camera_x_max_m >= camera_x_min_m, "camera_x_max_m", ">= camera_x_min_m", camera_x_max_m);
  Require(camera_x_max_m - camera_x_min_m <= 40.0, "camera_x_max_m", "at most 40 m from camera_x_min_m",
          camera_x_max_m);
  Require(camera_z_max_m >= camera_z_min_m, "camera_z_max_m", ">= camera_z_min_m", camera_z_max_m);
  Require(camera_z_min_m > 0.05, "camera_z_min_m", "> 0.05 m (above the floor)", camera_z_min_m);
  Require(camera_z_max_m < room_height_m - 0.05, "camera_z_max_m", "< room_height_m - 0.05 m", camera_z_max_m);
  Require(room_height_m >= 1.0 && room_height_m <= 10.0, "room_height_m", "in [1, 10] m", room_height_m);
  Require(texel_m >= 0.0005 && texel_m <= 0.05, "texel_m", "in [0.0005, 0.05] m", texel_m);
  Require(far_texel_m >= 0.0005 && far_texel_m <= 0.05, "far_texel_m", "in [0.0005, 0.05] m", far_texel_m);
}

// What a surface's texture is made from: its size, world normal (for shading) and texel edge.
struct SyntheticScene::SurfacePlan {
  Eigen::Vector3d extent, normal;
  double texel = 0.0;
  bool hidden = false;  // box faces flush with or behind the front wall or the floor
};

SyntheticScene::SyntheticScene(const SyntheticSceneOptions& opts) : opts_(opts) {
  opts_.Check();
  const double d = opts_.wall_distance_m;
  SceneRng rng(MixSeed64(opts_.seed ^ 0x5CE4E0000ull));
  SceneUniform uni(0.0, 1.0);

  // Room: wide enough that no view along the camera range sees past the dressed front wall.
  room_min_ = Eigen::Vector3d(opts_.camera_x_min_m - 0.9 * d - 1.0, -(d + 1.5), 0.0);
  room_max_ = Eigen::Vector3d(opts_.camera_x_max_m + 0.9 * d + 1.0, 0.0, opts_.room_height_m);

  const double bx0 = opts_.camera_x_min_m - 0.8 * d - 0.3, bx1 = opts_.camera_x_max_m + 0.8 * d + 0.3;
  const double bz0 = std::max(0.08, opts_.camera_z_min_m - 0.45 * d);
  const double bz1 = std::min(opts_.room_height_m - 0.08, opts_.camera_z_max_m + 0.45 * d);
  const BoxBand band{bx0, bx1, bz0, bz1};
  AddWallBoxes(band, d, rng, uni, &boxes_);
  // Floor boxes only when the floor is in view.
  if (d >= 1.2) AddFloorBoxes(band, d, rng, uni, &boxes_);
  BuildTextures(PlanSurfaces());
}

// Surfaces: face f = 2 * axis + (positive side ? 1 : 0); texture u along kTexU[axis], v along kTexV[axis].
std::vector<SyntheticScene::SurfacePlan> SyntheticScene::PlanSurfaces() const {
  const int n_surfaces = 6 + 6 * int(boxes_.size());
  std::vector<SurfacePlan> plan(static_cast<size_t>(n_surfaces));
  for (int s = 0; s < n_surfaces; ++s) {
    const int face = s % 6, axis = face / 2;
    const bool positive = face % 2 == 1;
    SurfacePlan& p = plan[size_t(s)];
    if (s < 6) {
      p.extent = room_max_ - room_min_;
      p.normal = (positive ? -1.0 : 1.0) * Eigen::Vector3d::Unit(axis);  // room faces look inwards
      p.texel = (axis == 1 && positive) ? opts_.texel_m : opts_.far_texel_m;
    } else {
      const SyntheticBox& b = boxes_[size_t(s / 6 - 1)];
      p.extent = 2.0 * b.half_extent;
      p.normal = b.world_from_box * ((positive ? 1.0 : -1.0) * Eigen::Vector3d::Unit(axis));
      p.texel = opts_.texel_m;
      p.hidden = BoxFaceHidden(b, axis, positive, room_min_, room_max_);
    }
  }
  return plan;
}

// One texture mip chain per surface, generated in parallel (each from its own seed, so the
// result does not depend on the thread count).
void SyntheticScene::BuildTextures(const std::vector<SurfacePlan>& plan) {
  const int n_surfaces = int(plan.size());
  textures_.resize(static_cast<size_t>(n_surfaces));
  const Eigen::Vector3d light = Eigen::Vector3d(-0.35, -0.6, 0.72).normalized();
#pragma omp parallel for schedule(dynamic)
  for (int s = 0; s < n_surfaces; ++s) {
    const SurfacePlan& p = plan[size_t(s)];
    const int axis = (s % 6) / 2;
    const int cols = int(std::ceil(p.extent[kTexU[axis]] / p.texel)) + 2;
    const int rows = int(std::ceil(p.extent[kTexV[axis]] / p.texel)) + 2;
    Texture& t = textures_[size_t(s)];
    t.inv_texel = float(1.0 / p.texel);
    t.shade_q8 = int(std::lround(256.0 * (0.55 + 0.45 * std::max(0.0, p.normal.dot(light)))));
    if (p.hidden) {  // never visible: a flat placeholder instead of a texture
      t.levels.emplace_back(4, 4, CV_8UC3, cv::Scalar(128, 128, 128));
      continue;
    }
    t.levels.push_back(GenerateTexture(cols, rows, p.texel, MixSeed64(opts_.seed * 0x100000001B3ull + uint64_t(s))));
    while (std::min(t.levels.back().cols, t.levels.back().rows) >= 8) {
      cv::Mat next;
      cv::pyrDown(t.levels.back(), next);
      t.levels.push_back(next);
    }
  }
}

size_t SyntheticScene::texture_bytes() const {
  size_t n = 0;
  for (const Texture& t : textures_)
    for (const cv::Mat& m : t.levels) n += m.total() * m.elemSize();
  return n;
}

void SyntheticScene::SampleColor(int surface, double u_m, double v_m, float footprint_m, uint8_t* bgr) const {
  const Texture& t = textures_[size_t(surface)];
  const float x0 = float(u_m) * t.inv_texel - 0.5f, y0 = float(v_m) * t.inv_texel - 0.5f;
  const float lod = FastLog2(std::max(footprint_m * t.inv_texel, 1e-6f));
  int c[3];
  const int n_levels = int(t.levels.size());
  if (lod <= 0.0f || n_levels == 1) {
    Bilinear(t.levels[0], x0, y0, c);
  } else {
    int l = int(lod);
    int wf = int((lod - float(l)) * 256.0f);
    if (l >= n_levels - 1) l = n_levels - 1, wf = 0;
    const float s0 = 1.0f / float(1 << l);
    Bilinear(t.levels[size_t(l)], x0 * s0, y0 * s0, c);
    if (wf > 0) {
      int c1[3];
      Bilinear(t.levels[size_t(l + 1)], x0 * s0 * 0.5f, y0 * s0 * 0.5f, c1);
      for (int k = 0; k < 3; ++k) c[k] += ((c1[k] - c[k]) * wf) >> 8;
    }
  }
  for (int k = 0; k < 3; ++k) {
    const int v = (c[k] * t.shade_q8 + 32768) >> 16;
    bgr[k] = uint8_t(v < 0 ? 0 : (v > 255 ? 255 : v));
  }
}

void SyntheticScene::Render(const Rigid3d& world_from_cam, const Intrinsics& K, cv::Mat* color_bgr8,
                            cv::Mat* depth_m32f, double max_depth_m, int row_begin, int row_end) const {
  RECON_CHECK(color_bgr8 != nullptr && depth_m32f != nullptr);
  if (K.HasDistortion()) throw ConfigError("synthetic rendering supports no lens distortion", "intrinsics.distortion");
  if (K.width <= 0 || K.height <= 0 || !(K.fx > 0) || !(K.fy > 0))
    throw ConfigError("synthetic rendering needs a positive image size and focal length", "intrinsics");
  const Eigen::Matrix3d R = world_from_cam.R();
  const Eigen::Vector3d c = world_from_cam.translation;
  if ((c.array() <= room_min_.array()).any() || (c.array() >= room_max_.array()).any())
    throw InputError("synthetic camera pose", "camera centre is outside the room");
  const int W = K.width, H = K.height;
  color_bgr8->create(H, W, CV_8UC3);
  depth_m32f->create(H, W, CV_32FC1);

  // World ray of pixel (u, v): d(u, v) = du * u + dv * v + d0 (camera-frame z component is 1,
  // so the ray parameter of a hit is its depth).
  const Eigen::Vector3d du = R.col(0) / K.fx, dv = R.col(1) / K.fy;
  const Eigen::Vector3d d0 = R.col(2) - K.cx / K.fx * R.col(0) - K.cy / K.fy * R.col(1);
  const float inv_f = float(1.0 / std::sqrt(K.fx * K.fy));

  const std::vector<FrameBox> fboxes = FrameBoxes(boxes_, R, c, du, dv, d0, K);
  RowBoxes row;
  row.boxes.reserve(fboxes.size());
  row.base.reserve(fboxes.size());
  const Eigen::Vector3d& rmin = room_min_;
  const Eigen::Vector3d& rmax = room_max_;

  const int v_end = row_end < 0 ? H : std::min(row_end, H);
  for (int v = std::max(row_begin, 0); v < v_end; ++v) {
    row.boxes.clear();
    row.base.clear();
    for (const FrameBox& f : fboxes)
      if (v >= f.v0 && v <= f.v1) {
        row.boxes.push_back(&f);
        row.base.push_back(f.dv * double(v) + f.d0);
      }
    const Eigen::Vector3d room_row = dv * double(v) + d0;
    const double b_cam = (v - K.cy) / K.fy;
    uint8_t* crow = color_bgr8->ptr<uint8_t>(v);
    float* drow = depth_m32f->ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3d d = room_row + du * double(u);
      PixelHit hit = RoomExit(c, d, rmin, rmax);
      NearestBoxEntry(row, u, &hit);
      const double t_best = hit.t;
      const int axis_best = hit.axis;
      const int j = kTexU[axis_best], l = kTexV[axis_best];
      const double a_cam = (u - K.cx) / K.fx;
      const float ray_norm = std::sqrt(float(a_cam * a_cam + b_cam * b_cam + 1.0));
      int surface;
      double su, sv, d_axis;
      if (hit.box < 0) {
        surface = 2 * axis_best + (hit.pos ? 1 : 0);
        su = c[j] + t_best * d[j] - rmin[j];
        sv = c[l] + t_best * d[l] - rmin[l];
        d_axis = d[axis_best];
      } else {
        const FrameBox& f = *row.boxes[size_t(hit.box)];
        const Eigen::Vector3d db = row.base[size_t(hit.box)] + f.du * double(u);
        surface = 6 + 6 * f.index + 2 * axis_best + (hit.pos ? 1 : 0);
        su = f.o[j] + t_best * db[j] + f.h[j];
        sv = f.o[l] + t_best * db[l] + f.h[l];
        d_axis = db[axis_best];
      }
      const float cos_inc = std::max(float(std::abs(d_axis)) / ray_norm, 0.08f);
      const float footprint = float(t_best) * inv_f * ray_norm / std::sqrt(cos_inc);
      SampleColor(surface, su, sv, footprint, crow + 3 * u);
      drow[u] = t_best <= max_depth_m ? float(t_best) : 0.0f;
    }
  }
}

bool SyntheticScene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double max_t,
                               SyntheticRayHit* hit) const {
  RECON_CHECK(hit != nullptr);
  double best = kInf;
  int best_surface = -1;
  Eigen::Vector3d best_normal = Eigen::Vector3d::Zero();
  double tn, tf;
  int an, af;
  if (Slab(origin, dir, room_min_, room_max_, &tn, &tf, &an, &af)) {
    // From outside the ray enters through the near face; from inside it leaves through the far one.
    if (tn > 0.0 && an >= 0) {
      best = tn, best_surface = 2 * an + (dir[an] < 0.0 ? 1 : 0);
      best_normal = (dir[an] < 0.0 ? 1.0 : -1.0) * Eigen::Vector3d::Unit(an);
    } else if (tf > 0.0 && af >= 0) {
      best = tf, best_surface = 2 * af + (dir[af] > 0.0 ? 1 : 0);
      best_normal = (dir[af] > 0.0 ? -1.0 : 1.0) * Eigen::Vector3d::Unit(af);
    }
  }
  for (size_t k = 0; k < boxes_.size(); ++k) {
    const SyntheticBox& b = boxes_[k];
    const Eigen::Matrix3d Rt = b.world_from_box.transpose();
    const Eigen::Vector3d o = Rt * (origin - b.center), db = Rt * dir;
    if (!Slab(o, db, -b.half_extent, b.half_extent, &tn, &tf, &an, &af)) continue;
    double t;
    int axis;
    bool pos;
    Eigen::Vector3d n_box;
    if (tn > 0.0 && an >= 0) {
      t = tn, axis = an, pos = db[an] < 0.0;
      n_box = (pos ? 1.0 : -1.0) * Eigen::Vector3d::Unit(an);
    } else if (tf > 0.0 && af >= 0) {  // origin inside the box
      t = tf, axis = af, pos = db[af] > 0.0;
      n_box = (pos ? -1.0 : 1.0) * Eigen::Vector3d::Unit(af);
    } else {
      continue;
    }
    if (t < best)
      best = t, best_surface = 6 + 6 * int(k) + 2 * axis + (pos ? 1 : 0), best_normal = b.world_from_box * n_box;
  }
  if (best_surface < 0 || best > max_t) return false;
  hit->t = best;
  hit->point = origin + best * dir;
  hit->normal = best_normal;
  hit->surface = best_surface;
  return true;
}

double SyntheticScene::DistanceToSurface(const Eigen::Vector3d& p_world) const {
  const Eigen::Vector3d room_center = 0.5 * (room_min_ + room_max_), room_half = 0.5 * (room_max_ - room_min_);
  double best = DistanceToBoxSurface(p_world - room_center, room_half);
  for (const SyntheticBox& b : boxes_)
    best = std::min(best, DistanceToBoxSurface(b.world_from_box.transpose() * (p_world - b.center), b.half_extent));
  return best;
}

}  // namespace recon
