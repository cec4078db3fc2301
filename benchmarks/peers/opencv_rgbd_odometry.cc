// Peer benchmark: OpenCV 4.6 cv::rgbd frame-to-frame odometry on an extracted session (10_frames/).
//
//   opencv_rgbd_odometry --frames WS/SESSION/10_frames --method rgbd|icp|rgbdicp --out TRAJ.tum
//                        [--json STATS.json] [--threads 2] [--max-pairs 0] [--max-depth 4]
//                        [--fallback constant_velocity|identity] [--rt-maps dst_from_src|src_from_dst]
//                        [--png-reader recon|opencv]
//   opencv_rgbd_odometry --frames DIR --export-depth-npy OUT_DIR
//
// Input: frames.tsv (id, timestamp_s, status, colour PNG, depth EXR relative to the folder; only
// status "ok" frames are used), intrinsics.yaml (fx fy cx cy width height of the extracted,
// undistorted images), colour PNG (converted to CV_8UC1 grey), depth EXR (single float channel
// "Y", or "Z" in files of older versions, metres, 0 = invalid; read with the OpenEXR API because
// OpenCV 4.6's EXR codec is off by default). Invalid depth is passed to OpenCV as NaN (as
// OpenCV's own odometry sample does), so the Gaussian depth pyramids do not blend holes in.
// Both files are decoded with the pipeline's own readers (pipeline/io/exr_fast_read.cc,
// pipeline/io/png_fast_read.cc), so the comparison charges both sides the same decoding cost;
// --png-reader opencv reads the colour with cv::imread instead (10.8 vs 3.9 ms per rpy frame).
//
// Methods (library defaults except the camera matrix and, when given, --max-depth):
//   rgbd     cv::rgbd::RgbdOdometry     photometric (Steinbruecker et al. 2011)
//   icp      cv::rgbd::ICPOdometry      point-to-plane ICP on the depth pyramid
//   rgbdicp  cv::rgbd::RgbdICPOdometry  both terms
// Each frame is prepared once (OdometryFrame cache, CACHE_ALL) and used as dst of pair (i-1, i)
// and src of pair (i, i+1). compute(src = frame i-1, dst = frame i) returns Rt with
// p_dst = Rt p_src (OpenCV documentation; verified on an exact synthetic session, see
// run_peers.sh), i.e. Rt = cam_i_from_cam_{i-1}; the trajectory is chained as
// world_from_cam_i = world_from_cam_{i-1} * Rt^-1 with world = the first frame's camera, as our
// align_pairs stage does. A pair fails when compute() returns false (or throws): the chain then
// uses the previous pair's motion (constant velocity, our default) or identity.
//
// Output: TUM trajectory (timestamp tx ty tz qx qy qz qw, camera-to-world, the frames'
// timestamps) and a JSON summary: pairs, failures and failed pair ids, per-pair time in ms
// (median and mean of prepare-new-frame + compute; and with the new frame's file loading), the
// worst pair (largest rotation of the chained motion, deg), total and wall seconds.
// cv::setNumThreads(--threads) (default 2, like our runs). Exit codes: 0 ok, 2 usage, 3 bad input.
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfThreading.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>
#include "pipeline/io/exr_fast_read.h"
#include "pipeline/io/png_fast_read.h"
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct FrameRow {
  long id = 0;
  double timestamp_s = 0;
  std::string color_file, depth_file;
};

struct Camera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

std::string Join(const std::string& a, const std::string& b) {
  return a.empty() || a.back() == '/' ? a + b : a + "/" + b;
}

std::vector<FrameRow> ReadFramesTsv(const std::string& dir) {
  const std::string path = Join(dir, "frames.tsv");
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open");
  std::vector<FrameRow> rows;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    std::vector<std::string> cols;
    std::string c;
    while (std::getline(s, c, '\t')) cols.push_back(c);
    if (cols.size() < 5) throw InputError(path + ": line " + std::to_string(line_no) + ": expected >= 5 columns");
    if (cols[2] != "ok") continue;
    FrameRow r;
    r.id = std::stol(cols[0]);
    r.timestamp_s = std::stod(cols[1]);
    r.color_file = cols[3];
    r.depth_file = cols[4];
    rows.push_back(r);
  }
  if (rows.empty()) throw InputError(path + ": no frame with status ok");
  return rows;
}

Camera ReadIntrinsics(const std::string& dir) {
  const std::string path = Join(dir, "intrinsics.yaml");
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open");
  std::map<std::string, std::string> kv;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    kv[line.substr(0, colon)] = line.substr(colon + 1);
  }
  auto num = [&](const char* k) {
    if (!kv.count(k)) throw InputError(path + ": missing key " + k);
    return std::stod(kv[k]);
  };
  Camera c;
  c.fx = num("fx"), c.fy = num("fy"), c.cx = num("cx"), c.cy = num("cy");
  c.width = static_cast<int>(num("width")), c.height = static_cast<int>(num("height"));
  if (kv.count("distortion")) {
    std::string d = kv["distortion"];
    for (char& ch : d)
      if (ch == '[' || ch == ']' || ch == ',') ch = ' ';
    std::istringstream s(d);
    double v;
    while (s >> v)
      if (v != 0) throw InputError(path + ": distortion is not zero (frames are expected undistorted)");
  }
  return c;
}

// CV_32FC1 metres, 0 = invalid.
// The same reader as the pipeline's (pipeline/io/exr_fast_read.cc, compiled in), so both sides pay
// the same decoding cost; tiled files through the C++ API.
cv::Mat ReadDepthExr(const std::string& path) {
  recon::ExrFastReadResult fast = recon::ReadExrFloatChannel(path, std::vector<std::string>{"Y", "Z"});
  if (fast.status == recon::ExrFastReadResult::kOk) return fast.image;
  if (fast.status == recon::ExrFastReadResult::kError) throw InputError(path + ": " + fast.message);
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    const char* name = file.header().channels().findChannel("Y") ? "Y" : "Z";  // "Z": files of older versions
    const Imf::Channel* z = file.header().channels().findChannel(name);
    if (!z || z->type != Imf::FLOAT) throw InputError(path + ": no float channel Y or Z");
    cv::Mat depth(h, w, CV_32FC1);
    Imf::FrameBuffer fb;
    char* base = reinterpret_cast<char*>(depth.ptr<float>()) -
                 (static_cast<ptrdiff_t>(dw.min.x) + static_cast<ptrdiff_t>(dw.min.y) * w) * sizeof(float);
    fb.insert(name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * w));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return depth;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path + ": " + e.what());
  }
}

struct LoadedFrame {
  cv::Mat grey;     // CV_8UC1
  cv::Mat depth_m;  // CV_32FC1, NaN = invalid
};

bool g_png_opencv = false;  // --png-reader opencv

cv::Mat ReadColour(const std::string& path) {
  if (!g_png_opencv) {
    // One fread of the file's size (an istreambuf_iterator copy cost 2.7 ms per frame, 0.05 here).
    std::string bytes;
    if (FILE* f = std::fopen(path.c_str(), "rb")) {
      if (std::fseek(f, 0, SEEK_END) == 0) {
        const long size = std::ftell(f);
        std::rewind(f);
        if (size > 0) {
          bytes.resize(static_cast<size_t>(size));
          bytes.resize(std::fread(&bytes[0], 1, bytes.size(), f));
        }
      }
      std::fclose(f);
    }
    recon::PngFastReadResult png = recon::DecodePngFast(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    if (png.status == recon::PngFastReadResult::kOk) return png.image;
    if (png.status == recon::PngFastReadResult::kError) throw InputError(path + ": " + png.message);
  }
  return cv::imread(path, cv::IMREAD_COLOR);
}

LoadedFrame LoadFrame(const std::string& dir, const FrameRow& r, const Camera& cam) {
  LoadedFrame f;
  const std::string cpath = Join(dir, r.color_file);
  const cv::Mat color = ReadColour(cpath);
  if (color.empty()) throw InputError(cpath + ": cannot read colour image");
  cv::cvtColor(color, f.grey, cv::COLOR_BGR2GRAY);
  f.depth_m = ReadDepthExr(Join(dir, r.depth_file));
  if (f.grey.size() != f.depth_m.size() || f.grey.cols != cam.width || f.grey.rows != cam.height)
    throw InputError(cpath + ": colour/depth/intrinsics sizes differ");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int y = 0; y < f.depth_m.rows; ++y) {
    float* row = f.depth_m.ptr<float>(y);
    for (int x = 0; x < f.depth_m.cols; ++x)
      if (!(row[x] > 0.f) || !std::isfinite(row[x])) row[x] = nan;
  }
  return f;
}

// .npy v1.0, little-endian float32, C order.
void WriteNpy(const std::string& path, const cv::Mat& m) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(m.rows) + ", " +
                       std::to_string(m.cols) + "), }";
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path + ": cannot write");
  out.write("\x93NUMPY\x01\x00", 8);
  const uint16_t len = static_cast<uint16_t>(header.size());
  const char len_le[2] = {static_cast<char>(len & 0xff), static_cast<char>(len >> 8)};
  out.write(len_le, 2);
  out.write(header.data(), header.size());
  for (int y = 0; y < m.rows; ++y) out.write(reinterpret_cast<const char*>(m.ptr<float>(y)), m.cols * sizeof(float));
  if (!out) throw InputError(path + ": write failed");
}

double RotationAngleDeg(const cv::Matx44d& T) {
  const double c = std::clamp((T(0, 0) + T(1, 1) + T(2, 2) - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}
double TranslationNorm(const cv::Matx44d& T) {
  return std::sqrt(T(0, 3) * T(0, 3) + T(1, 3) * T(1, 3) + T(2, 3) * T(2, 3));
}

cv::Matx44d InverseRigid(const cv::Matx44d& T) {
  cv::Matx44d inv = cv::Matx44d::eye();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) inv(r, c) = T(c, r);
  for (int r = 0; r < 3; ++r) inv(r, 3) = -(inv(r, 0) * T(0, 3) + inv(r, 1) * T(1, 3) + inv(r, 2) * T(2, 3));
  return inv;
}

// Quaternion x y z w of the rotation block (re-orthonormalised through SVD first).
void ToQuaternion(const cv::Matx44d& T, double q[4]) {
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = T(r, c);
  cv::SVD svd(cv::Mat(R), cv::SVD::FULL_UV);
  cv::Mat Rm = svd.u * svd.vt;
  if (cv::determinant(Rm) < 0) Rm = -Rm;  // cannot happen for a rotation; keeps the sign sane
  const cv::Matx33d M(Rm);
  const double tr = M(0, 0) + M(1, 1) + M(2, 2);
  double w, x, y, z;
  if (tr > 0) {
    const double s = std::sqrt(tr + 1.0) * 2;
    w = 0.25 * s, x = (M(2, 1) - M(1, 2)) / s, y = (M(0, 2) - M(2, 0)) / s, z = (M(1, 0) - M(0, 1)) / s;
  } else if (M(0, 0) > M(1, 1) && M(0, 0) > M(2, 2)) {
    const double s = std::sqrt(1.0 + M(0, 0) - M(1, 1) - M(2, 2)) * 2;
    w = (M(2, 1) - M(1, 2)) / s, x = 0.25 * s, y = (M(0, 1) + M(1, 0)) / s, z = (M(0, 2) + M(2, 0)) / s;
  } else if (M(1, 1) > M(2, 2)) {
    const double s = std::sqrt(1.0 + M(1, 1) - M(0, 0) - M(2, 2)) * 2;
    w = (M(0, 2) - M(2, 0)) / s, x = (M(0, 1) + M(1, 0)) / s, y = 0.25 * s, z = (M(1, 2) + M(2, 1)) / s;
  } else {
    const double s = std::sqrt(1.0 + M(2, 2) - M(0, 0) - M(1, 1)) * 2;
    w = (M(1, 0) - M(0, 1)) / s, x = (M(0, 2) + M(2, 0)) / s, y = (M(1, 2) + M(2, 1)) / s, z = 0.25 * s;
  }
  if (w < 0) w = -w, x = -x, y = -y, z = -z;
  q[0] = x, q[1] = y, q[2] = z, q[3] = w;
}

void WriteTum(const std::string& path, const std::vector<double>& stamps, const std::vector<cv::Matx44d>& poses,
              const std::string& comment) {
  const std::string tmp = path + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) throw InputError(path + ": cannot write");
  std::fprintf(f, "# %s\n# timestamp tx ty tz qx qy qz qw\n", comment.c_str());
  for (size_t i = 0; i < poses.size(); ++i) {
    double q[4];
    ToQuaternion(poses[i], q);
    std::fprintf(f, "%.6f %.10f %.10f %.10f %.12f %.12f %.12f %.12f\n", stamps[i], poses[i](0, 3), poses[i](1, 3),
                 poses[i](2, 3), q[0], q[1], q[2], q[3]);
  }
  if (std::fclose(f) != 0 || std::rename(tmp.c_str(), path.c_str()) != 0) throw InputError(path + ": write failed");
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int Usage(const char* msg) {
  std::fprintf(
      stderr,
      "opencv_rgbd_odometry: %s\nusage: opencv_rgbd_odometry --frames DIR --method rgbd|icp|rgbdicp --out TRAJ.tum\n"
      "         [--json STATS.json] [--threads 2] [--max-pairs 0] [--max-depth M]\n"
      "         [--fallback constant_velocity|identity] [--rt-maps dst_from_src|src_from_dst]\n"
      "         [--png-reader recon|opencv]\n"
      "       opencv_rgbd_odometry --frames DIR --export-depth-npy OUT_DIR\n",
      msg);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string frames_dir, method, out_path, json_path, npy_dir, fallback = "constant_velocity",
                                                                rt_maps = "dst_from_src", png_reader = "recon";
  int threads = 2;
  long max_pairs = 0;
  double max_depth_m = -1;  // < 0: OpenCV default (4 m)
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--frames")
        frames_dir = next();
      else if (a == "--method")
        method = next();
      else if (a == "--out")
        out_path = next();
      else if (a == "--json")
        json_path = next();
      else if (a == "--threads")
        threads = std::stoi(next());
      else if (a == "--max-pairs")
        max_pairs = std::stol(next());
      else if (a == "--max-depth")
        max_depth_m = std::stod(next());
      else if (a == "--fallback")
        fallback = next();
      else if (a == "--rt-maps")
        rt_maps = next();
      else if (a == "--png-reader")
        png_reader = next();
      else if (a == "--export-depth-npy")
        npy_dir = next();
      else if (a == "-h" || a == "--help")
        return Usage("help"), 0;
      else
        return Usage(("unknown argument " + a).c_str());
    } catch (const std::exception& e) {
      return Usage(e.what());
    }
  }
  if (frames_dir.empty()) return Usage("--frames is required");
  if (npy_dir.empty()) {
    if (method != "rgbd" && method != "icp" && method != "rgbdicp")
      return Usage("--method must be rgbd, icp or rgbdicp");
    if (out_path.empty()) return Usage("--out is required");
    if (fallback != "constant_velocity" && fallback != "identity")
      return Usage("--fallback: constant_velocity|identity");
    if (rt_maps != "dst_from_src" && rt_maps != "src_from_dst") return Usage("--rt-maps: dst_from_src|src_from_dst");
    if (png_reader != "recon" && png_reader != "opencv") return Usage("--png-reader: recon|opencv");
    g_png_opencv = png_reader == "opencv";
    if (threads < 1 || max_pairs < 0) return Usage("--threads >= 1, --max-pairs >= 0");
  }
  const auto t_start = Clock::now();
  try {
    Imf::setGlobalThreadCount(0);
    cv::setNumThreads(threads);
    const std::vector<FrameRow> rows = ReadFramesTsv(frames_dir);
    const Camera cam = ReadIntrinsics(frames_dir);

    if (!npy_dir.empty()) {  // depth for the Open3D peer (python's cv2 cannot read the "Z" channel)
      for (const FrameRow& r : rows) {
        cv::Mat d = ReadDepthExr(Join(frames_dir, r.depth_file));
        char name[32];
        std::snprintf(name, sizeof(name), "%06ld.npy", r.id);
        WriteNpy(Join(npy_dir, name), d);
      }
      std::printf("wrote %zu depth .npy files to %s\n", rows.size(), npy_dir.c_str());
      return 0;
    }

    const cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
    cv::Ptr<cv::rgbd::Odometry> odo;
    if (method == "rgbd") {
      auto o = cv::rgbd::RgbdOdometry::create(K);
      if (max_depth_m > 0) o->setMaxDepth(max_depth_m);
      odo = o;
    } else if (method == "icp") {
      auto o = cv::rgbd::ICPOdometry::create(K);
      if (max_depth_m > 0) o->setMaxDepth(max_depth_m);
      odo = o;
    } else {
      auto o = cv::rgbd::RgbdICPOdometry::create(K);
      if (max_depth_m > 0) o->setMaxDepth(max_depth_m);
      odo = o;
    }

    size_t n = rows.size();
    if (max_pairs > 0) n = std::min(n, static_cast<size_t>(max_pairs) + 1);
    std::vector<double> stamps{rows[0].timestamp_s};
    std::vector<cv::Matx44d> poses{cv::Matx44d::eye()};
    std::vector<double> ms_compute, ms_with_io;
    std::vector<long> failed_ids;
    double io_s = 0, compute_s = 0;
    double worst_rot = -1, worst_trans = 0;
    long worst_id0 = -1, worst_id1 = -1;
    cv::Matx44d last_motion = cv::Matx44d::eye();  // cam_i_from_cam_{i-1}

    auto t0 = Clock::now();
    LoadedFrame lf = LoadFrame(frames_dir, rows[0], cam);
    io_s += MsSince(t0) / 1e3;
    t0 = Clock::now();
    cv::Ptr<cv::rgbd::OdometryFrame> prev =
        cv::rgbd::OdometryFrame::create(lf.grey, lf.depth_m, cv::Mat(), cv::Mat(), static_cast<int>(rows[0].id));
    odo->prepareFrameCache(prev, cv::rgbd::OdometryFrame::CACHE_ALL);
    compute_s += MsSince(t0) / 1e3;

    for (size_t i = 1; i < n; ++i) {
      const auto t_io = Clock::now();
      lf = LoadFrame(frames_dir, rows[i], cam);
      const double io_ms = MsSince(t_io);
      const auto t_c = Clock::now();
      cv::Ptr<cv::rgbd::OdometryFrame> cur =
          cv::rgbd::OdometryFrame::create(lf.grey, lf.depth_m, cv::Mat(), cv::Mat(), static_cast<int>(rows[i].id));
      cv::Mat Rt;
      bool ok = false;
      try {
        odo->prepareFrameCache(cur, cv::rgbd::OdometryFrame::CACHE_ALL);
        ok = odo->compute(prev, cur, Rt);
      } catch (const cv::Exception& e) {
        std::fprintf(stderr, "pair %ld-%ld: OpenCV exception: %s\n", rows[i - 1].id, rows[i].id, e.what());
        ok = false;
      }
      const double c_ms = MsSince(t_c);
      io_s += io_ms / 1e3;
      compute_s += c_ms / 1e3;
      ms_compute.push_back(c_ms);
      ms_with_io.push_back(c_ms + io_ms);
      cv::Matx44d motion;  // cam_i_from_cam_{i-1}
      if (ok && Rt.rows == 4 && Rt.cols == 4 && cv::checkRange(Rt)) {
        cv::Mat rt64;
        Rt.convertTo(rt64, CV_64F);
        const cv::Matx44d m(rt64.ptr<double>());
        motion = rt_maps == "dst_from_src" ? m : InverseRigid(m);
        last_motion = motion;
      } else {
        if (ok) ok = false;  // non-finite result counts as a failure
        failed_ids.push_back(rows[i - 1].id);
        motion = fallback == "identity" ? cv::Matx44d::eye() : last_motion;
      }
      const double rot = RotationAngleDeg(motion);
      if (rot > worst_rot)
        worst_rot = rot, worst_trans = TranslationNorm(motion), worst_id0 = rows[i - 1].id, worst_id1 = rows[i].id;
      poses.push_back(poses.back() * InverseRigid(motion));
      stamps.push_back(rows[i].timestamp_s);
      prev = cur;
    }

    const size_t pairs = n - 1;
    WriteTum(out_path, stamps, poses,
             "OpenCV " + std::string(CV_VERSION) + " cv::rgbd " + method +
                 " odometry, frame-to-frame; camera-to-world, world = first frame's camera");
    const double wall_s = MsSince(t_start) / 1e3;
    const double mean_ms =
        ms_compute.empty() ? 0 : std::accumulate(ms_compute.begin(), ms_compute.end(), 0.0) / ms_compute.size();
    std::ostringstream js;
    js.precision(9);
    js << "{\"peer\": \"opencv_" << method << "\", \"opencv_version\": \"" << CV_VERSION << "\", \"frames\": " << n
       << ", \"frames_listed\": " << rows.size() << ", \"pairs\": " << pairs << ", \"failures\": " << failed_ids.size()
       << ", \"failed_pair_first_ids\": [";
    for (size_t k = 0; k < failed_ids.size() && k < 50; ++k) js << (k ? ", " : "") << failed_ids[k];
    js << "], \"median_ms_per_pair\": " << Median(ms_compute) << ", \"mean_ms_per_pair\": " << mean_ms
       << ", \"median_ms_per_pair_with_io\": " << Median(ms_with_io) << ", \"compute_s\": " << compute_s
       << ", \"io_s\": " << io_s << ", \"wall_s\": " << wall_s << ", \"threads\": " << threads
       << ", \"max_depth_m\": " << (max_depth_m > 0 ? max_depth_m : 4.0) << ", \"fallback\": \"" << fallback
       << "\", \"png_reader\": \"" << png_reader << "\", \"rt_maps\": \"" << rt_maps
       << "\", \"worst_pair\": {\"id0\": " << worst_id0 << ", \"id1\": " << worst_id1
       << ", \"rotation_deg\": " << worst_rot << ", \"translation_m\": " << worst_trans << "}}\n";
    if (!json_path.empty()) {
      std::ofstream jf(json_path);
      if (!(jf << js.str())) throw InputError(json_path + ": cannot write");
    }
    std::printf("opencv_%s: %zu pairs, %zu failures, median %.1f ms/pair (%.1f with I/O), wall %.2f s\n",
                method.c_str(), pairs, failed_ids.size(), Median(ms_compute), Median(ms_with_io), wall_s);
    return 0;
  } catch (const InputError& e) {
    std::fprintf(stderr, "opencv_rgbd_odometry: %s\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "opencv_rgbd_odometry: %s\n", e.what());
    return 3;
  }
}
