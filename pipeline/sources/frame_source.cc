#include "pipeline/sources/frame_source.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>
#include <set>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/color_image.h"
#include "pipeline/io/exr_depth.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/sources/laser_scan.h"

namespace recon {
namespace fs = std::filesystem;
namespace {

struct StampedPath {
  double t = 0;
  std::string path;
};

// Every list of timestamps (rgb.txt, depth.txt, associations.txt's two columns, ground truth)
// passes the same check: finite, not negative, strictly increasing (so no duplicates). lines[i]
// is the 1-based line of t[i] in file (0: unknown, the value is named instead).
void CheckStamps(const std::string& file, const std::vector<double>& t, const std::vector<int>& lines,
                 const std::string& column) {
  for (size_t i = 0; i < t.size(); ++i) {
    const std::string at = (i < lines.size() && lines[i] > 0 ? "line " + std::to_string(lines[i]) + ": " : "") +
                           column + " " + std::to_string(t[i]);
    if (!std::isfinite(t[i])) throw InputError(file, at + " is not a finite number");
    if (t[i] < 0) throw InputError(file, at + " is negative");
    if (i > 0 && t[i] == t[i - 1]) throw InputError(file, at + " repeats the one before (duplicate entry)");
    if (i > 0 && t[i] < t[i - 1]) throw InputError(file, at + " is before the one above (timestamps must increase)");
  }
}

// The lines of a list file with content ('#' comments and blank lines left out), with their
// 1-based numbers. Read whole so that an unreadable file says why (not an empty list).
std::vector<std::pair<int, std::string>> ListLines(const std::string& file) {
  if (DirExists(file)) throw InputError(file, "is a folder, not a list file");
  std::istringstream in(ReadFileToString(file));
  std::vector<std::pair<int, std::string>> out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    out.emplace_back(n, line);
  }
  return out;
}

// TUM list file: "timestamp path" per line, '#' comments.
std::vector<StampedPath> ReadTumList(const std::string& file) {
  std::vector<StampedPath> out;
  std::vector<double> t;
  std::vector<int> lines;
  for (const auto& [n, line] : ListLines(file)) {
    std::istringstream ss(line);
    StampedPath sp;
    if (!(ss >> sp.t >> sp.path)) throw InputError(file, "line " + std::to_string(n) + ": expected 'timestamp path'");
    out.push_back(sp);
    t.push_back(sp.t);
    lines.push_back(n);
  }
  CheckStamps(file, t, lines, "timestamp");
  return out;
}

timestamp_ns_t ToNs(double t) { return static_cast<timestamp_ns_t>(std::llround(t * 1e9)); }

void AttachGroundTruth(const std::string& gt_file, const std::vector<double>& stamps, double max_dt, SessionSource* s) {
  const std::vector<StampedPose> gt = ReadTumTrajectory(gt_file);
  if (gt.empty()) return;
  std::vector<double> gt_t;
  for (const StampedPose& p : gt) gt_t.push_back(p.timestamp_s);
  CheckStamps(gt_file, gt_t, {}, "timestamp");
  size_t attached = 0;
  for (size_t i = 0; i < s->frames.size(); ++i) {
    const double t = stamps[i];
    auto it =
        std::lower_bound(gt.begin(), gt.end(), t, [](const StampedPose& r, double v) { return r.timestamp_s < v; });
    const StampedPose* best = nullptr;
    if (it != gt.end()) best = &*it;
    if (it != gt.begin() && (!best || std::abs((it - 1)->timestamp_s - t) <= std::abs(best->timestamp_s - t)))
      best = &*(it - 1);
    if (best && std::abs(best->timestamp_s - t) <= max_dt) {
      s->frames[i].world_from_cam = best->world_from_cam;
      ++attached;
    }
  }
  s->has_ground_truth = attached > 0;
}

std::optional<Intrinsics> ReadIntrinsicsTxt(const std::string& file) {
  if (!FileExists(file)) return std::nullopt;
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    Intrinsics k;
    if (!(ss >> k.fx >> k.fy >> k.cx >> k.cy >> k.width >> k.height))
      throw InputError(file, "expected 'fx fy cx cy width height [k1 k2 p1 p2 k3]'");
    for (double& d : k.distortion)
      if (!(ss >> d)) {
        d = 0;
        break;
      }
    return k;
  }
  throw InputError(file, "no intrinsics line");
}

// Reads a row-major N x N matrix of whitespace-separated numbers from in; throws InputError(path,
// where + "expected a NxN matrix") when the stream runs out or holds something else.
template <int N>
Eigen::Matrix<double, N, N> ReadMatrix(std::istream& in, const std::string& path, const std::string& where = "") {
  Eigen::Matrix<double, N, N> m;
  for (int r = 0; r < N; ++r)
    for (int c = 0; c < N; ++c)
      if (!(in >> m(r, c)))
        throw InputError(path, where + "expected a " + std::to_string(N) + "x" + std::to_string(N) + " matrix");
  return m;
}

}  // namespace

std::vector<std::string> SortedFiles(const std::string& dir) {
  std::vector<std::string> out;
  if (!DirExists(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::pair<size_t, size_t>> AssociateTimestamps(const std::vector<double>& a, const std::vector<double>& b,
                                                           double max_dt_s) {
  // associate.py: all candidate pairs within max_dt, taken greedily by increasing |dt|.
  std::vector<std::tuple<double, size_t, size_t>> cand;
  for (size_t i = 0; i < a.size(); ++i) {
    auto lo = std::lower_bound(b.begin(), b.end(), a[i] - max_dt_s);
    for (auto it = lo; it != b.end() && *it <= a[i] + max_dt_s; ++it)
      cand.emplace_back(std::abs(*it - a[i]), i, static_cast<size_t>(it - b.begin()));
  }
  std::sort(cand.begin(), cand.end());
  std::vector<char> used_a(a.size(), 0), used_b(b.size(), 0);
  std::vector<std::pair<size_t, size_t>> out;
  for (const auto& [dt, i, j] : cand) {
    if (used_a[i] || used_b[j]) continue;
    used_a[i] = used_b[j] = 1;
    out.emplace_back(i, j);
  }
  std::sort(out.begin(), out.end());
  return out;
}

SessionSource OpenTumFolder(const std::string& root, const SourceOptions& opts) {
  if (!DirExists(root)) throw InputError(root, "TUM folder does not exist");
  SessionSource s;
  s.type = "tum";
  s.root = root;
  s.depth_scale = 5000.0;
  std::vector<double> stamps;
  const std::string assoc = JoinPath(root, "associations.txt");
  if (FileExists(assoc) || DirExists(assoc)) {
    std::vector<double> depth_stamps;
    std::vector<int> lines;
    for (const auto& [n, line] : ListLines(assoc)) {
      std::istringstream ss(line);
      double t1, t2;
      std::string p1, p2;
      if (!(ss >> t1 >> p1 >> t2 >> p2))
        throw InputError(assoc, "line " + std::to_string(n) + ": expected 'rgb_ts rgb_path depth_ts depth_path'");
      if (std::isfinite(t1) && std::isfinite(t2) && std::abs(t1 - t2) > opts.association_max_dt_s)
        throw InputError(assoc, "line " + std::to_string(n) + ": colour and depth are " +
                                    std::to_string(std::lround(std::abs(t1 - t2) * 1e3)) +
                                    " ms apart, more than the association tolerance of " +
                                    std::to_string(std::lround(opts.association_max_dt_s * 1e3)) + " ms");
      depth_stamps.push_back(t2);
      lines.push_back(n);
      FrameRecord f;
      f.timestamp_ns = ToNs(t1);
      f.depth_timestamp_ns = ToNs(t2);
      f.color_path = JoinPath(root, p1);
      f.depth_path = JoinPath(root, p2);
      s.frames.push_back(f);
      stamps.push_back(t1);
    }
    CheckStamps(assoc, stamps, lines, "colour timestamp");
    CheckStamps(assoc, depth_stamps, lines, "depth timestamp");
  } else {
    const std::string rgb_txt = JoinPath(root, "rgb.txt"), depth_txt = JoinPath(root, "depth.txt");
    if (!FileExists(rgb_txt)) throw InputError(rgb_txt, "missing: a TUM folder needs rgb.txt or associations.txt");
    if (!FileExists(depth_txt))
      throw InputError(depth_txt, "missing: a TUM folder needs depth.txt or associations.txt");
    const auto rgb = ReadTumList(rgb_txt), depth = ReadTumList(depth_txt);
    std::vector<double> ta, tb;
    for (const auto& r : rgb) ta.push_back(r.t);
    for (const auto& d : depth) tb.push_back(d.t);
    for (const auto& [i, j] : AssociateTimestamps(ta, tb, opts.association_max_dt_s)) {
      FrameRecord f;
      f.timestamp_ns = ToNs(rgb[i].t);
      f.depth_timestamp_ns = ToNs(depth[j].t);
      f.color_path = JoinPath(root, rgb[i].path);
      f.depth_path = JoinPath(root, depth[j].path);
      s.frames.push_back(f);
      stamps.push_back(rgb[i].t);
    }
  }
  for (size_t i = 0; i < s.frames.size(); ++i) s.frames[i].id = static_cast<frame_id_t>(i);
  s.intrinsics = ReadIntrinsicsTxt(JoinPath(root, "intrinsics.txt"));
  const std::string gt = JoinPath(root, "groundtruth.txt");
  if (FileExists(gt)) AttachGroundTruth(gt, stamps, opts.association_max_dt_s, &s);
  return s;
}

SessionSource OpenSevenScenesFolder(const std::string& root, const SourceOptions&) {
  if (!DirExists(root)) throw InputError(root, "7-Scenes folder does not exist");
  SessionSource s;
  s.type = "sevenscenes";
  s.root = root;
  s.depth_scale = 1000.0;
  std::string dir = DirExists(JoinPath(root, "frames")) ? JoinPath(root, "frames") : root;
  std::vector<std::string> bases;
  for (const auto& f : SortedFiles(dir)) {
    const std::string name = fs::path(f).filename().string();
    const size_t p = name.find(".depth.png");
    if (name.rfind("frame-", 0) == 0 && p != std::string::npos && p + 10 == name.size())
      bases.push_back(JoinPath(dir, name.substr(0, p)));
  }
  if (bases.empty()) throw InputError(dir, "no frame-NNNNNN.depth.png files (not a 7-Scenes folder?)");
  bool all_poses = true;
  for (size_t i = 0; i < bases.size(); ++i) {
    FrameRecord f;
    f.id = static_cast<frame_id_t>(i);
    f.color_path = FileExists(bases[i] + ".color.png") ? bases[i] + ".color.png" : bases[i] + ".color.jpg";
    f.depth_path = bases[i] + ".depth.png";
    if (!FileExists(f.color_path))
      throw InputError(bases[i] + ".color.png", "missing colour image for this depth image");
    // 7-Scenes has no timestamps: the nominal 30 Hz, as the shared copy's groundtruth.txt uses.
    const int idx = std::stoi(fs::path(bases[i]).filename().string().substr(6));
    f.timestamp_ns = static_cast<timestamp_ns_t>(std::llround(idx * 1e9 / 30.0));
    const std::string pose = bases[i] + ".pose.txt";
    if (FileExists(pose)) {
      std::ifstream in(pose);
      const Eigen::Matrix4d m = ReadMatrix<4>(in, pose);
      // Orthonormalise: the shipped rotations are orthonormal only to ~3e-4.
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.topLeftCorner<3, 3>(), Eigen::ComputeFullU | Eigen::ComputeFullV);
      Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
      f.world_from_cam = Rigid3d(R, Eigen::Vector3d(m.topRightCorner<3, 1>()));
    } else {
      all_poses = false;
    }
    s.frames.push_back(f);
  }
  s.has_ground_truth = all_poses;
  const std::string kfile = JoinPath(root, "camera-intrinsics.txt");
  if (FileExists(kfile)) {
    std::ifstream in(kfile);
    const Eigen::Matrix3d K = ReadMatrix<3>(in, kfile);
    Intrinsics k;
    k.fx = K(0, 0);
    k.fy = K(1, 1);
    k.cx = K(0, 2);
    k.cy = K(1, 2);
    s.intrinsics = k;
  }
  return s;
}

SessionSource OpenOpen3dFolder(const std::string& root, const SourceOptions&) {
  if (!DirExists(root)) throw InputError(root, "Open3D folder does not exist");
  SessionSource s;
  s.type = "open3d";
  s.root = root;
  s.depth_scale = 1000.0;
  const auto colors = SortedFiles(JoinPath(root, "color")), depths = SortedFiles(JoinPath(root, "depth"));
  if (colors.empty())
    throw InputError(JoinPath(root, "color"), "no colour images (an Open3D folder has color/ and depth/)");
  if (colors.size() != depths.size())
    throw InputError(root, "color/ has " + std::to_string(colors.size()) + " images but depth/ has " +
                               std::to_string(depths.size()));
  std::vector<std::pair<std::string, std::string>> pairs;  // colour, depth
  for (size_t i = 0; i < colors.size(); ++i) pairs.emplace_back(colors[i], depths[i]);
  // rgbd.match ("depth_path color_path" per line), when present, is the pairing; it is checked
  // like every list: well formed, every file there, no file twice.
  const std::string match = JoinPath(root, "rgbd.match");
  if (FileExists(match) || DirExists(match)) {
    pairs.clear();
    std::set<std::string> seen;
    for (const auto& [n, line] : ListLines(match)) {
      std::istringstream ss(line);
      std::string d, c, extra;
      if (!(ss >> d >> c) || (ss >> extra))
        throw InputError(match, "line " + std::to_string(n) + ": expected 'depth_path color_path'");
      for (const std::string& p : {d, c}) {
        if (!FileExists(JoinPath(root, p)))
          throw InputError(match, "line " + std::to_string(n) + ": " + p + " does not exist");
        if (!seen.insert(p).second)
          throw InputError(match, "line " + std::to_string(n) + ": " + p + " is listed twice (duplicate entry)");
      }
      pairs.emplace_back(JoinPath(root, c), JoinPath(root, d));
    }
    if (pairs.empty()) throw InputError(match, "no 'depth_path color_path' line");
  }
  for (size_t i = 0; i < pairs.size(); ++i) {
    FrameRecord f;
    f.id = static_cast<frame_id_t>(i);
    f.timestamp_ns = static_cast<timestamp_ns_t>(std::llround(i * 1e9 / 30.0));  // no stamps: nominal 30 Hz
    f.color_path = pairs[i].first;
    f.depth_path = pairs[i].second;
    s.frames.push_back(f);
  }
  // Camera: the first *.json at the root with an intrinsic_matrix (Open3D PinholeCameraIntrinsic).
  for (const auto& f : SortedFiles(root)) {
    if (fs::path(f).extension() != ".json") continue;
    try {
      const YAML::Node n = YAML::LoadFile(f);  // JSON is YAML
      if (!n["intrinsic_matrix"]) continue;
      const YAML::Node m = n["intrinsic_matrix"];
      if (!m.IsSequence() || m.size() != 9) throw InputError(f, "intrinsic_matrix must have 9 values");
      Intrinsics k;  // column-major 3x3: [fx 0 0, 0 fy 0, cx cy 1]
      k.fx = m[0].as<double>();
      k.fy = m[4].as<double>();
      k.cx = m[6].as<double>();
      k.cy = m[7].as<double>();
      if (n["width"]) k.width = n["width"].as<int>();
      if (n["height"]) k.height = n["height"].as<int>();
      s.intrinsics = k;
      break;
    } catch (const YAML::Exception& e) {
      throw InputError(f, std::string("not a valid camera JSON: ") + e.what());
    }
  }
  const std::string log = JoinPath(root, "trajectory.log");
  if (FileExists(log)) {
    std::ifstream in(log);
    size_t n = 0;
    int a, b, c;
    while (in >> a >> b >> c) {
      const Eigen::Matrix4d m = ReadMatrix<4>(in, log, "entry " + std::to_string(n) + ": ");
      if (a >= 0 && static_cast<size_t>(a) < s.frames.size()) s.frames[a].world_from_cam = Rigid3d::FromMatrix(m);
      ++n;
    }
    s.has_ground_truth = std::all_of(s.frames.begin(), s.frames.end(),
                                     [](const FrameRecord& f) { return f.world_from_cam.has_value(); });
  }
  return s;
}

std::optional<Intrinsics> TumIntrinsicsFromFolderName(const std::string& root) {
  std::string name = fs::path(root).lexically_normal().filename().string();
  if (name.empty()) name = fs::path(root).lexically_normal().parent_path().filename().string();
  auto has = [&](const char* a, const char* b) {
    return name.find(a) != std::string::npos || name.find(b) != std::string::npos;
  };
  Intrinsics k;  // 640x480
  if (has("freiburg1", "fr1")) {
    k.fx = 517.3;
    k.fy = 516.5;
    k.cx = 318.6;
    k.cy = 255.3;
    k.distortion = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};
    return k;
  }
  if (has("freiburg2", "fr2")) {
    k.fx = 520.9;
    k.fy = 521.0;
    k.cx = 325.1;
    k.cy = 249.7;
    k.distortion = {0.2312, -0.7849, -0.0033, -0.0001, 0.9172};
    return k;
  }
  if (has("freiburg3", "fr3")) {
    k.fx = 535.4;
    k.fy = 539.2;
    k.cx = 320.1;
    k.cy = 247.6;
    return k;
  }
  return std::nullopt;
}

SessionSource OpenSession(const std::string& type, const std::string& root, const SourceOptions& opts) {
  if (type == "tum") return OpenTumFolder(root, opts);
  if (type == "sevenscenes") return OpenSevenScenesFolder(root, opts);
  if (type == "open3d") return OpenOpen3dFolder(root, opts);
  if (type == "uos" || type == "uos_scans") return OpenUosFolder(root);
  if (type == "clouds") return OpenCloudFolder(root);
  if (type == "points") return OpenPointsFolder(root);
  throw ConfigError("no folder loader for source '" + type + "'", "source");
}

cv::Mat LoadColor(const std::string& path) { return ReadColorImage(path); }

cv::Mat LoadDepthMetres(const std::string& path, double depth_scale) {
  if (!FileExists(path)) throw InputError(path, "missing depth image");
  if (fs::path(path).extension() == ".exr") return ReadDepthExr(path);
  const cv::Mat raw = ReadDepthPng16(path);
  if (raw.type() != CV_16UC1) throw InputError(path, "depth image is not 16-bit single channel");
  cv::Mat depth;
  raw.convertTo(depth, CV_32F, 1.0 / depth_scale);
  return depth;
}

}  // namespace recon
