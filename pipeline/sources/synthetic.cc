#include "pipeline/sources/synthetic.h"
#include "pipeline/core/seed.h"

#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fmt/format.h>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/synthetic_options.h"

namespace recon {
namespace fs = std::filesystem;
namespace {

std::string Num(double v) { return fmt::format("{:.17g}", v); }

constexpr double kCameraHeightM = 1.3;
constexpr double kPi = 3.14159265358979323846;

// Level camera looking at the front wall: camera x = world +x, y = world -z, z = world +y.
Eigen::Matrix3d LevelWorldFromCam() {
  Eigen::Matrix3d R;
  R << 1, 0, 0,  //
      0, 0, 1,   //
      0, -1, 0;
  return R;
}

// Camera looking from p at target with world +z up (camera y points down).
Eigen::Matrix3d LookAt(const Eigen::Vector3d& p, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - p).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.col(0) = x, R.col(1) = y, R.col(2) = z;
  return R;
}

struct Wobble {
  double amplitude[3];  // yaw (camera y), pitch (camera x), roll (camera z), rad
  double omega[3];      // rad per frame
  double phase[3];      // rad
  Eigen::Matrix3d At(int i) const {
    double a[3];
    for (int k = 0; k < 3; ++k) a[k] = amplitude[k] * std::sin(omega[k] * i + phase[k]);
    return (Eigen::AngleAxisd(a[0], Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(a[1], Eigen::Vector3d::UnitX()) *
            Eigen::AngleAxisd(a[2], Eigen::Vector3d::UnitZ()))
        .toRotationMatrix();
  }
};

// Sinusoidal wobble with RMS angular rate step_deg per frame: sum_k (A_k w_k)^2 / 2 = rate^2.
// For the loop every period divides num_frames, so the wobble closes with the loop.
Wobble MakeWobble(const SyntheticOptions& opts, bool periodic) {
  std::mt19937_64 rng(MixSeed64(opts.seed ^ 0x3077B1Eull));
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const double w[3] = {0.7, 0.55, 0.45};
  const double wn = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  const double rate = opts.step_deg * kPi / 180.0;
  Wobble wb;
  for (int k = 0; k < 3; ++k) {
    const double period = 45.0 + 30.0 * uni(rng);
    wb.phase[k] = 2.0 * kPi * uni(rng);
    if (periodic) {
      const double cycles = std::max(1.0, std::round(opts.num_frames / period));
      wb.omega[k] = 2.0 * kPi * cycles / opts.num_frames;
    } else {
      wb.omega[k] = 2.0 * kPi / period;
    }
    wb.amplitude[k] = std::sqrt(2.0) * rate * (w[k] / wn) / wb.omega[k];
  }
  return wb;
}

void WriteTextFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.flush();
  if (!out) throw OutputError(path.string(), std::string("cannot write: ") + std::strerror(errno));
}

// Encoded in memory and written atomically, so a full disk is an OutputError with the system's reason.
void WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<uint8_t> png;
  if (!cv::imencode(".png", image, png)) throw OutputError(path, "cannot encode PNG");
  WriteFileAtomic(path, png.data(), png.size());
}

std::string ReadTextFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

// Bounds tighter than the field tables' (those are applied by CheckLimits) and cross-field ones.
void SyntheticNoiseOptions::Check() const {
  CheckLimits(*this);
  Require(depth_sigma0_m <= 0.5, "depth_sigma0_m", "in [0, 0.5] m", depth_sigma0_m);
  Require(depth_sigma_k_per_m <= 0.5, "depth_sigma_k_per_m", "in [0, 0.5] 1/m", depth_sigma_k_per_m);
  Require(depth_sigma_z0_m <= 10.0, "depth_sigma_z0_m", "in [0, 10] m", depth_sigma_z0_m);
  Require(depth_quantisation_per_m <= 0.1, "depth_quantisation_per_m", "in [0, 0.1] 1/m", depth_quantisation_per_m);
  Require(edge_jump_fraction <= 10.0, "edge_jump_fraction", "in (0, 10]", edge_jump_fraction);
  Require(color_sigma <= 100.0, "color_sigma", "in [0, 100] grey levels", color_sigma);
}

double SyntheticPresetDistanceM(const std::string& preset) {
  if (preset == "near") return 0.8;
  if (preset == "middle") return 1.5;
  if (preset == "far") return 2.5;
  throw ConfigError("must be one of near, middle, far (got '" + preset + "')", "preset");
}

void SyntheticOptions::Check() const {
  CheckLimits(*this);  // preset, trajectory, camera, noise, ... against the field tables
  Require(depth_delay_max_s <= 0.5 / fps, "depth_delay_max_s", "in [0, 0.5 / fps] s", depth_delay_max_s);
  Require(colour_from_depth.empty() || colour_from_depth.size() == 6, "colour_from_depth",
          "empty or 6 values (rx ry rz deg, tx ty tz m)", static_cast<double>(colour_from_depth.size()));
  Require(num_frames <= 100000, "num_frames", "in [1, 100000]", num_frames);
  const Intrinsics& K = intrinsics;
  Require(K.width >= 16 && K.width <= 8192, "camera.width", "in [16, 8192] px", K.width);
  Require(K.height >= 16 && K.height <= 8192, "camera.height", "in [16, 8192] px", K.height);
  Require(std::isfinite(K.fx), "camera.fx", "finite", K.fx);
  Require(std::isfinite(K.fy), "camera.fy", "finite", K.fy);
  Require(std::isfinite(K.cx), "camera.cx", "finite", K.cx);
  Require(std::isfinite(K.cy), "camera.cy", "finite", K.cy);
  if (K.HasDistortion())
    throw ConfigError("must be all zero: synthetic frames are ideal pinhole images", "camera.distortion");
  Require(step_m <= 0.5, "step_m", "in [0, 0.5] m", step_m);
  Require(step_deg <= 10.0, "step_deg", "in [0, 10] deg", step_deg);
  if (trajectory == "trail")
    Require((num_frames - 1) * step_m <= 12.0, "step_m",
            "such that the trail (num_frames - 1) * step_m is at most 12 m", step_m);
  if (trajectory == "walk")
    Require(walk_pass_frames * step_m <= 12.0, "step_m",
            "such that a walk pass (walk_pass_frames * step_m) is at most 12 m", step_m);
  if (trajectory == "loop")
    Require(num_frames * step_m <= 2.0 * kPi * 0.9, "step_m",
            "such that the loop circumference num_frames * step_m is at most 5.65 m (radius 0.9 m)", step_m);
  Require(fps <= 1000.0, "fps", "in (0, 1000] Hz", fps);
  Require(first_timestamp_s <= 1e10, "first_timestamp_s", "in [0, 1e10] s", first_timestamp_s);
  CheckUnder("noise.", [&] { noise.Check(); });
}

uint64_t SyntheticFrameSeed(uint64_t session_seed, int index) {
  return MixSeed64(MixSeed64(session_seed) ^ (0xF4A3E5ull + uint64_t(uint32_t(index)) * 0x9E3779B97F4A7C15ull));
}

double SyntheticTimestampS(const SyntheticOptions& opts, int index) {
  return double(SyntheticTimestampNs(opts, index) / 1000) * 1e-6;
}

timestamp_ns_t SyntheticTimestampNs(const SyntheticOptions& opts, int index) {
  const long long us = std::llround(opts.first_timestamp_s * 1e6 + double(index) * 1e6 / opts.fps);
  return timestamp_ns_t(us) * 1000;
}

std::vector<Rigid3d> MakeTrajectory(const SyntheticOptions& opts) {
  opts.Check();
  const double d = SyntheticPresetDistanceM(opts.preset);
  const Eigen::Vector3d anchor(0.0, -d, kCameraHeightM);
  const int n = opts.num_frames;
  std::vector<Rigid3d> poses;
  poses.reserve(size_t(n));
  if (opts.trajectory == "stationary") {
    for (int i = 0; i < n; ++i) poses.emplace_back(LevelWorldFromCam(), anchor);
  } else if (opts.trajectory == "trail") {
    const Wobble wb = MakeWobble(opts, false);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d p = anchor + Eigen::Vector3d((i - 0.5 * (n - 1)) * opts.step_m, 0.0, 0.0);
      poses.emplace_back(Eigen::Matrix3d(LevelWorldFromCam() * wb.At(i)), p);
    }
  } else if (opts.trajectory == "walk") {
    // Back and forth along the wall: a triangle wave in x with passes of walk_pass_frames, every
    // other pass kWalkLaneOffsetM farther from the wall, so revisits see the same places from a
    // slightly different lane. The span is fixed, so the scene (and its memory) does not grow
    // with the session.
    const Wobble wb = MakeWobble(opts, false);
    const int pf = opts.walk_pass_frames;
    const double span = pf * opts.step_m;
    for (int i = 0; i < n; ++i) {
      const int pass = i / pf;
      const int k = i % pf;
      const double s = (pass % 2 == 0 ? k : pf - k) * opts.step_m - 0.5 * span;
      const double lane = (pass / 2) % 2 == 0 ? 0.0 : -kWalkLaneOffsetM;
      poses.emplace_back(Eigen::Matrix3d(LevelWorldFromCam() * wb.At(i)), anchor + Eigen::Vector3d(s, lane, 0.0));
    }
  } else {  // loop
    const Wobble wb = MakeWobble(opts, true);
    const double radius = n * opts.step_m / (2.0 * kPi);
    const Eigen::Vector3d target = anchor + Eigen::Vector3d(0.0, d, 0.0);
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * kPi * i / n;
      const Eigen::Vector3d p = anchor + radius * Eigen::Vector3d(std::cos(a), 0.0, std::sin(a));
      poses.emplace_back(Eigen::Matrix3d(LookAt(p, target) * wb.At(i)), p);
    }
  }
  return poses;
}

double SyntheticDepthDelayS(const SyntheticOptions& opts, int index) {
  if (opts.depth_delay_max_s <= 0) return 0.0;
  const uint64_t b = MixSeed64(SyntheticFrameSeed(opts.seed, index) ^ 0xDE1A7ull);
  const double u = double(b >> 11) * (1.0 / 9007199254740992.0);  // [0, 1)
  return std::round((2.0 * u - 1.0) * opts.depth_delay_max_s * 1e6) * 1e-6;
}

namespace {

// The camera at frame time index + delay * fps: linear between the neighbouring frame poses
// (rotation by slerp), extrapolated from the last step past either end.
Rigid3d PoseAtDelay(const std::vector<Rigid3d>& traj, int index, double delay_s, double fps) {
  const double f = delay_s * fps;
  if (f == 0.0 || traj.size() < 2) return traj[size_t(index)];
  const int n = int(traj.size());
  int a = f > 0 ? index : index - 1;
  a = std::clamp(a, 0, n - 2);
  const double s = double(index) + f - double(a);  // position between a and a + 1
  const Rigid3d& A = traj[size_t(a)];
  const Rigid3d& B = traj[size_t(a + 1)];
  const Eigen::Quaterniond q = A.rotation.slerp(s, B.rotation);
  return Rigid3d(q, A.translation + s * (B.translation - A.translation));
}

}  // namespace

SyntheticSceneOptions MakeSceneOptions(const SyntheticOptions& opts) {
  const std::vector<Rigid3d> poses = MakeTrajectory(opts);
  SyntheticSceneOptions s;
  s.seed = opts.seed;
  s.wall_distance_m = SyntheticPresetDistanceM(opts.preset);
  s.camera_height_m = kCameraHeightM;
  s.camera_x_min_m = s.camera_z_min_m = 1e30;
  s.camera_x_max_m = s.camera_z_max_m = -1e30;
  for (const Rigid3d& p : poses) {
    s.camera_x_min_m = std::min(s.camera_x_min_m, p.translation.x());
    s.camera_x_max_m = std::max(s.camera_x_max_m, p.translation.x());
    s.camera_z_min_m = std::min(s.camera_z_min_m, p.translation.z());
    s.camera_z_max_m = std::max(s.camera_z_max_m, p.translation.z());
  }
  // About 1.2 texels per pixel at the wall, within the 1.8-2.5 mm band: near frames stay sharp.
  const double focal = std::sqrt(opts.intrinsics.fx * opts.intrinsics.fy);
  s.texel_m = std::clamp(1.2 * s.wall_distance_m / focal, 0.0018, 0.0025);
  s.far_texel_m = 0.004;
  return s;
}

namespace {

// Standard normal deviate from 32 random bits: inverse CDF by table (4097 knots, linear
// interpolation, tails clamped at +-3.66 sigma). Deterministic and ~10x faster than
// std::normal_distribution; the variance is 1 within 0.5 %.
class GaussTable {
 public:
  GaussTable() {
    for (int k = 0; k <= kN; ++k) {
      const double p = std::clamp(double(k) / kN, 0.5 / kN, 1.0 - 0.5 / kN);
      double lo = -10.0, hi = 10.0;  // bisection on Phi(x) = p
      for (int it = 0; it < 80; ++it) {
        const double mid = 0.5 * (lo + hi);
        (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
      }
      table_[k] = float(0.5 * (lo + hi));
    }
  }
  float operator()(uint32_t bits) const {
    const uint32_t idx = bits >> 20;
    const float frac = float(bits & 0xFFFFFu) * (1.0f / 1048576.0f);
    return table_[idx] + frac * (table_[idx + 1] - table_[idx]);
  }

 private:
  static constexpr int kN = 4096;
  float table_[kN + 1];
};

const GaussTable& Gauss() {
  static const GaussTable table;
  return table;
}

// Counter-based random bits of item i in a stream: independent of visiting order.
inline uint64_t Bits(uint64_t stream, uint64_t i) { return MixSeed64(stream + i * 0xD1B54A32D192ED03ull); }
inline float Unit(uint32_t bits) { return float(bits >> 8) * (1.0f / 16777216.0f); }  // [0, 1)

}  // namespace

void ApplySyntheticNoise(const SyntheticNoiseOptions& noise, uint64_t frame_seed, cv::Mat* color_bgr8,
                         cv::Mat* depth_m32f) {
  if (!noise.enabled) return;
  const GaussTable& gauss = Gauss();
  if (depth_m32f != nullptr && !depth_m32f->empty()) {
    RECON_CHECK(depth_m32f->type() == CV_32FC1);
    const uint64_t stream = MixSeed64(frame_seed ^ 0xDE97Bull);
    const cv::Mat clean = depth_m32f->clone();  // discontinuities are judged on the clean depth
    const int H = clean.rows, W = clean.cols;
    const float q = float(noise.depth_quantisation_per_m);
    for (int r = 0; r < H; ++r) {
      const float* c0 = clean.ptr<float>(r);
      const float* cu = clean.ptr<float>(std::max(r - 1, 0));
      const float* cd = clean.ptr<float>(std::min(r + 1, H - 1));
      float* out = depth_m32f->ptr<float>(r);
      for (int c = 0; c < W; ++c) {
        const float z = c0[c];
        if (!(z > 0.0f)) continue;
        const uint64_t b = Bits(stream, uint64_t(r) * uint64_t(W) + uint64_t(c));
        const float n01 = gauss(uint32_t(b)), u = Unit(uint32_t(b >> 32));
        const float jump = float(noise.edge_jump_fraction) * z;
        const float nb[4] = {c0[std::max(c - 1, 0)], c0[std::min(c + 1, W - 1)], cu[c], cd[c]};
        bool discontinuity = false;
        for (float zn : nb) discontinuity |= !(zn > 0.0f) || std::abs(zn - z) > jump;
        // One uniform decides both holes: [0, hole) random, then edge pixels with the given probability.
        const float hole = float(noise.hole_fraction);
        if (u < hole || (discontinuity && (u - hole) < float(noise.edge_hole_probability) * (1.0f - hole))) {
          out[c] = 0.0f;
          continue;
        }
        const float dz = z - float(noise.depth_sigma_z0_m);
        const float sigma = float(noise.depth_sigma0_m) + float(noise.depth_sigma_k_per_m) * dz * dz;
        float zn = z + sigma * n01;
        if (q > 0.0f && zn > 0.0f) zn = 1.0f / (std::round(1.0f / (zn * q)) * q);
        out[c] = zn > 0.0f && std::isfinite(zn) ? zn : 0.0f;
      }
    }
  }
  if (color_bgr8 != nullptr && !color_bgr8->empty() && noise.color_sigma > 0.0) {
    RECON_CHECK(color_bgr8->type() == CV_8UC3);
    const uint64_t stream = MixSeed64(frame_seed ^ 0xC0102ull);
    const float s = float(noise.color_sigma);
    const int W = color_bgr8->cols;
    for (int r = 0; r < color_bgr8->rows; ++r) {
      uint8_t* p = color_bgr8->ptr<uint8_t>(r);
      for (int c = 0; c < W; ++c, p += 3) {
        const uint64_t i = 2 * (uint64_t(r) * uint64_t(W) + uint64_t(c));
        const uint64_t b0 = Bits(stream, i), b1 = Bits(stream, i + 1);
        const float n[3] = {gauss(uint32_t(b0)), gauss(uint32_t(b0 >> 32)), gauss(uint32_t(b1))};
        for (int k = 0; k < 3; ++k) {
          const int v = int(std::lround(float(p[k]) + s * n[k]));
          p[k] = uint8_t(std::clamp(v, 0, 255));
        }
      }
    }
  }
}

SyntheticSession::SyntheticSession(const SyntheticOptions& opts) : opts_(opts) {
  opts_.Check();
  trajectory_ = MakeTrajectory(opts_);
  scene_ = std::make_unique<SyntheticScene>(MakeSceneOptions(opts_));
}

// Renders an image taken at time offset delay_s from frame `index` (its centre row), row by row
// under a rolling shutter.
void SyntheticSession::RenderAt(int index, double delay_s, cv::Mat* color_bgr8, cv::Mat* depth_m32f) const {
  const Intrinsics& K = opts_.intrinsics;
  const double readout = opts_.rolling_shutter_readout_s;
  if (readout <= 0) {
    scene_->Render(PoseAtDelay(trajectory_, index, delay_s, opts_.fps), K, color_bgr8, depth_m32f, opts_.max_depth_m);
    return;
  }
  color_bgr8->create(K.height, K.width, CV_8UC3);
  depth_m32f->create(K.height, K.width, CV_32FC1);
  for (int v = 0; v < K.height; ++v) {
    const double t = delay_s + readout * (v - K.cy) / K.height;
    scene_->Render(PoseAtDelay(trajectory_, index, t, opts_.fps), K, color_bgr8, depth_m32f, opts_.max_depth_m, v,
                   v + 1);
  }
}

Eigen::Matrix4d SyntheticColourFromDepth(const SyntheticOptions& o) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  if (o.colour_from_depth.size() != 6) return T;
  const double d = M_PI / 180.0;
  const std::vector<double>& c = o.colour_from_depth;
  T.topLeftCorner<3, 3>() =
      (Eigen::AngleAxisd(c[2] * d, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(c[1] * d, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(c[0] * d, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(c[3], c[4], c[5]);
  return T;
}

void SyntheticSession::RenderColourCamera(int index, cv::Mat* color_bgr8) const {
  Intrinsics K = opts_.intrinsics;
  if (opts_.colour_focal_px > 0) K.fx = K.fy = opts_.colour_focal_px;
  const Rigid3d world_from_colour =
      Rigid3d::FromMatrix(trajectory_[size_t(index)].ToMatrix() * SyntheticColourFromDepth(opts_).inverse());
  cv::Mat unused_depth;
  scene_->Render(world_from_colour, K, color_bgr8, &unused_depth, opts_.max_depth_m);
}

void SyntheticSession::RenderFrame(int index, cv::Mat* color_bgr8, cv::Mat* depth_m32f) const {
  RECON_CHECK(index >= 0 && index < opts_.num_frames);
  RenderAt(index, 0.0, color_bgr8, depth_m32f);
  const double delay_s = SyntheticDepthDelayS(opts_, index);
  if (opts_.colour_from_depth.size() == 6) RenderColourCamera(index, color_bgr8);
  if (delay_s != 0.0) {  // the depth image from where the camera was at the depth's capture time
    cv::Mat unused_color;
    RenderAt(index, delay_s, &unused_color, depth_m32f);
  }
  ApplySyntheticNoise(opts_.noise, SyntheticFrameSeed(opts_.seed, index), color_bgr8, depth_m32f);
}

Frame SyntheticSession::MakeFrame(int index) const {
  Frame f;
  f.id = frame_id_t(index);
  f.timestamp_ns = SyntheticTimestampNs(opts_, index);
  f.depth_timestamp_ns = f.timestamp_ns + timestamp_ns_t(std::llround(SyntheticDepthDelayS(opts_, index) * 1e9));
  RenderFrame(index, &f.color, &f.depth_m);
  f.intrinsics = opts_.intrinsics;
  f.world_from_cam = trajectory_[size_t(index)];
  return f;
}

void RenderFrame(const SyntheticOptions& opts, int index, cv::Mat* color_bgr8, cv::Mat* depth_m32f) {
  opts.Check();
  if (index < 0 || index >= opts.num_frames)
    throw ConfigError("frame index " + std::to_string(index) + " outside [0, " + std::to_string(opts.num_frames) + ")",
                      "synthetic.num_frames");
  SyntheticSession(opts).RenderFrame(index, color_bgr8, depth_m32f);
}

std::string SyntheticOptionsText(const SyntheticOptions& o) {
  std::ostringstream s;
  const Intrinsics& K = o.intrinsics;
  const SyntheticNoiseOptions& n = o.noise;
  s << "# rgbd-recon synthetic session (sources/synthetic.h), producer version " << RECON_VERSION
    << ", renderer revision " << kSyntheticRendererRevision << "\n"
    << "preset = " << o.preset << "\ntrajectory = " << o.trajectory << "\nnum_frames = " << o.num_frames
    << "\nintrinsics = " << K.width << " " << K.height << " " << Num(K.fx) << " " << Num(K.fy) << " " << Num(K.cx)
    << " " << Num(K.cy) << "\nstep_m = " << Num(o.step_m) << "\nstep_deg = " << Num(o.step_deg) << "\nseed = " << o.seed
    << "\nfps = " << Num(o.fps) << "\nfirst_timestamp_s = " << Num(o.first_timestamp_s)
    << "\nmax_depth_m = " << Num(o.max_depth_m) << "\nnoise.enabled = " << (n.enabled ? "true" : "false")
    << "\nnoise.depth_sigma0_m = " << Num(n.depth_sigma0_m)
    << "\nnoise.depth_sigma_k_per_m = " << Num(n.depth_sigma_k_per_m)
    << "\nnoise.depth_sigma_z0_m = " << Num(n.depth_sigma_z0_m)
    << "\nnoise.depth_quantisation_per_m = " << Num(n.depth_quantisation_per_m)
    << "\nnoise.hole_fraction = " << Num(n.hole_fraction)
    << "\nnoise.edge_hole_probability = " << Num(n.edge_hole_probability)
    << "\nnoise.edge_jump_fraction = " << Num(n.edge_jump_fraction) << "\nnoise.color_sigma = " << Num(n.color_sigma)
    << "\n";
  if (o.trajectory == "walk") s << "walk_pass_frames = " << o.walk_pass_frames << "\n";
  if (o.depth_delay_max_s > 0)
    s << "depth_delay_max_s = " << Num(o.depth_delay_max_s) << "\n";  // (older folders have none)
  if (o.rolling_shutter_readout_s > 0)
    s << "rolling_shutter_readout_s = " << Num(o.rolling_shutter_readout_s) << "\n";  // (older folders have none)
  if (o.colour_from_depth.size() == 6) {
    s << "colour_from_depth =";
    for (double c : o.colour_from_depth) s << " " << Num(c);
    s << "\ncolour_focal_px = " << Num(o.colour_focal_px) << "\n";
  }
  return s.str();
}

namespace {

// TUM timestamps (s, 6 decimals) of the colour images, or of the depth images (with their delay).
std::vector<std::string> TumStamps(const SyntheticOptions& opts, bool depth) {
  std::vector<std::string> stamps(static_cast<size_t>(opts.num_frames));
  for (int i = 0; i < opts.num_frames; ++i)
    stamps[size_t(i)] =
        fmt::format("{:.6f}", SyntheticTimestampS(opts, i) + (depth ? SyntheticDepthDelayS(opts, i) : 0.0));
  return stamps;
}

// rgb/<stamp>.png and depth/<stamp>.png (16-bit, 5000 per metre) of every frame into dir; throws
// InputError(dir) naming the first frame that could not be written.
void RenderTumImages(const SyntheticSession& session, const std::vector<std::string>& stamps,
                     const std::vector<std::string>& depth_stamps, const fs::path& dir) {
  const int n = static_cast<int>(stamps.size());
  std::vector<std::string> errors(static_cast<size_t>(n));
#pragma omp parallel for schedule(dynamic)
  for (int i = 0; i < n; ++i) {
    try {
      cv::Mat color, depth;
      session.RenderFrame(i, &color, &depth);
      cv::Mat depth16(depth.size(), CV_16UC1);
      for (int r = 0; r < depth.rows; ++r) {
        const float* z = depth.ptr<float>(r);
        uint16_t* o = depth16.ptr<uint16_t>(r);
        for (int c = 0; c < depth.cols; ++c) {
          const long v = z[c] > 0.0f ? std::lround(double(z[c]) * 5000.0) : 0;
          o[c] = uint16_t(std::clamp(v, 0L, 65535L));
        }
      }
      const std::string rgb_path = (dir / "rgb" / (stamps[size_t(i)] + ".png")).string();
      const std::string depth_path = (dir / "depth" / (depth_stamps[size_t(i)] + ".png")).string();
      WritePng(rgb_path, color);
      WritePng(depth_path, depth16);
    } catch (const std::exception& e) {
      errors[size_t(i)] = e.what();
    }
  }
  for (int i = 0; i < n; ++i)
    if (!errors[size_t(i)].empty()) {
      std::error_code ec;
      fs::remove_all(dir, ec);
      throw OutputError(dir.string(), "frame " + std::to_string(i) + ": " + errors[size_t(i)]);
    }
}

// rgb.txt, depth.txt, associations.txt, groundtruth.txt (world_from_cam) and intrinsics.txt.
void WriteTumLists(const SyntheticOptions& opts, const std::vector<Rigid3d>& trajectory,
                   const std::vector<std::string>& stamps, const std::vector<std::string>& depth_stamps,
                   const fs::path& dir) {
  const std::string file = "# file: 'synthetic " + opts.preset + " " + opts.trajectory + "'\n";
  std::string rgb = "# color images\n" + file + "# timestamp filename\n";
  std::string depth = "# depth maps\n" + file + "# timestamp filename\n";
  std::string gt = "# ground truth trajectory (camera-to-world, quaternion scalar last)\n" + file +
                   "# timestamp tx ty tz qx qy qz qw\n";
  std::string assoc;
  for (size_t i = 0; i < stamps.size(); ++i) {
    const std::string& s = stamps[i];
    const std::string& ds = depth_stamps[i];
    rgb += s + " rgb/" + s + ".png\n";
    depth += ds + " depth/" + ds + ".png\n";
    assoc += s + " rgb/" + s + ".png " + ds + " depth/" + ds + ".png\n";
    const Rigid3d& p = trajectory[i];
    Eigen::Quaterniond q = p.rotation.normalized();
    if (q.w() < 0) q.coeffs() *= -1.0;
    gt += fmt::format("{} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f} {:.9f}\n", s, p.translation.x(), p.translation.y(),
                      p.translation.z(), q.x(), q.y(), q.z(), q.w());
  }
  const Intrinsics& K = opts.intrinsics;
  WriteTextFile(dir / "rgb.txt", rgb);
  WriteTextFile(dir / "depth.txt", depth);
  WriteTextFile(dir / "associations.txt", assoc);
  WriteTextFile(dir / "groundtruth.txt", gt);
  WriteTextFile(dir / "intrinsics.txt", fmt::format("# fx fy cx cy width height\n{:.9g} {:.9g} {:.9g} {:.9g} {} {}\n",
                                                    K.fx, K.fy, K.cx, K.cy, K.width, K.height));
}

}  // namespace

void WriteSyntheticTumFolder(const SyntheticOptions& opts, const std::string& dir) {
  opts.Check();
  if (dir.empty()) throw ConfigError("output folder must not be empty", "synthetic.path");
  const fs::path target = fs::path(dir).lexically_normal();
  const fs::path clean_target = target.filename().empty() ? target.parent_path() : target;
  const std::string options_text = SyntheticOptionsText(opts);
  bool replace = false;
  std::error_code ec;
  if (fs::exists(clean_target, ec)) {
    if (!fs::is_directory(clean_target, ec))
      throw InputError(clean_target.string(), "exists and is not a folder; refusing to overwrite");
    if (fs::exists(clean_target / "synthetic_options.txt", ec)) {
      if (ReadTextFile(clean_target / "synthetic_options.txt") == options_text) return;  // up to date
      replace = true;
    } else if (fs::is_empty(clean_target, ec)) {
      fs::remove(clean_target, ec);
    } else {
      throw InputError(clean_target.string(),
                       "exists and was not written by the synthetic source (no synthetic_options.txt); "
                       "refusing to overwrite");
    }
  }
  if (clean_target.has_parent_path()) {
    fs::create_directories(clean_target.parent_path(), ec);
    if (ec) throw InputError(clean_target.parent_path().string(), "cannot create folder: " + ec.message());
  }
  const std::string pid = std::to_string(long(::getpid()));
  const fs::path tmp = clean_target.string() + ".partial-" + pid;
  fs::remove_all(tmp, ec);  // our own leftover (same name and pid) from an interrupted call
  fs::create_directories(tmp / "rgb", ec);
  if (!ec) fs::create_directories(tmp / "depth", ec);
  if (ec) throw InputError(tmp.string(), "cannot create folder: " + ec.message());

  const SyntheticSession session(opts);
  const std::vector<std::string> stamps = TumStamps(opts, false), depth_stamps = TumStamps(opts, true);
  RenderTumImages(session, stamps, depth_stamps, tmp);
  WriteTumLists(opts, session.trajectory(), stamps, depth_stamps, tmp);
  WriteTextFile(tmp / "synthetic_options.txt", options_text);

  if (replace) {
    const fs::path old = clean_target.string() + ".old-" + pid;
    fs::remove_all(old, ec);
    fs::rename(clean_target, old, ec);
    if (ec) throw InputError(clean_target.string(), "cannot move the previous synthetic folder aside: " + ec.message());
    fs::rename(tmp, clean_target, ec);
    if (ec) throw InputError(clean_target.string(), "cannot rename " + tmp.string() + ": " + ec.message());
    fs::remove_all(old, ec);
  } else {
    fs::rename(tmp, clean_target, ec);
    if (ec) throw InputError(clean_target.string(), "cannot rename " + tmp.string() + ": " + ec.message());
  }
}

}  // namespace recon
