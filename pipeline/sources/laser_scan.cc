#include "pipeline/sources/laser_scan.h"

#ifdef RECON_SOURCES_WITH_PCL
#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#endif

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace fs = std::filesystem;
namespace {

const Eigen::Matrix3d kFlipY = Eigen::Vector3d(1, -1, 1).asDiagonal();

std::string LowerExtension(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

// Numbers of one text line; stops at the first token that is not a number.
std::vector<double> LineNumbers(const char* b, const char* e) {
  std::vector<double> v;
  std::string line(b, e);
  const char* p = line.c_str();
  for (;;) {
    char* end = nullptr;
    const double x = std::strtod(p, &end);
    if (end == p) break;
    v.push_back(x);
    p = end;
  }
  return v;
}

// Calls f(line_number, numbers) for every non-empty, non-comment line of a text file.
template <class F> void ForEachNumberLine(const std::string& path, F&& f) {
  const std::string text = ReadFileToString(path);
  size_t pos = 0;
  int n = 0;
  while (pos < text.size()) {
    size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    ++n;
    const char* b = text.data() + pos;
    const char* e = text.data() + nl;
    while (b < e && (*b == ' ' || *b == '\t')) ++b;
    if (b < e && *b != '#' && *b != '\r') f(n, LineNumbers(b, e), std::string(b, e));
    pos = nl + 1;
  }
}

bool Finite(const Eigen::Vector3f& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

// Invalid points keep a finite reported position (a no-return reading still gives the beam).
void PushPoint(LaserScan* s, const Eigen::Vector3f& p, bool valid) {
  s->points.push_back(Finite(p) ? p : Eigen::Vector3f::Zero());
  s->valid.push_back(valid && Finite(p) ? 1 : 0);
}

#ifdef RECON_SOURCES_WITH_PCL
// Reads field `name` of point i of a PCLPointCloud2 as double; the field's datatype decides.
double FieldValue(const pcl::PCLPointCloud2& c, const pcl::PCLPointField& f, size_t i) {
  const uint8_t* p = c.data.data() + i * c.point_step + f.offset;
  switch (f.datatype) {
    case pcl::PCLPointField::INT8:
      return *reinterpret_cast<const int8_t*>(p);
    case pcl::PCLPointField::UINT8:
      return *p;
    case pcl::PCLPointField::INT16: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case pcl::PCLPointField::UINT16: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case pcl::PCLPointField::INT32: {
      int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case pcl::PCLPointField::UINT32: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case pcl::PCLPointField::FLOAT32: {
      float v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case pcl::PCLPointField::FLOAT64: {
      double v;
      std::memcpy(&v, p, 8);
      return v;
    }
    default:
      return std::nan("");
  }
}

const pcl::PCLPointField* FindField(const pcl::PCLPointCloud2& c, const std::string& name) {
  for (const auto& f : c.fields)
    if (f.name == name) return &f;
  return nullptr;
}

#endif

SessionSource LaserSessionOf(const std::string& type, const std::string& root, const std::vector<std::string>& files) {
  if (!DirExists(root)) throw InputError(root, "missing session folder");
  if (files.empty()) throw InputError(root, "no scan files for source '" + type + "'");
  SessionSource s;
  s.type = type;
  s.root = root;
  s.laser = true;
  s.depth_scale = 1.0;
  for (size_t i = 0; i < files.size(); ++i) {
    FrameRecord r;
    r.id = static_cast<frame_id_t>(i);
    r.timestamp_ns = static_cast<timestamp_ns_t>(i) * 1000000000LL;  // no per-scan time: index in seconds
    r.scan_path = files[i];
    s.frames.push_back(r);
  }
  return s;
}

std::vector<std::string> FilesWithExtensions(const std::string& root, const std::vector<std::string>& exts) {
  std::vector<std::string> out;
  for (const auto& f : SortedFiles(root))
    if (std::find(exts.begin(), exts.end(), LowerExtension(f)) != exts.end()) out.push_back(f);
  return out;
}

}  // namespace

size_t LaserScan::CountValid() const { return static_cast<size_t>(std::count(valid.begin(), valid.end(), 1)); }

LaserScan ReadUosScan(const std::string& path) {
  if (!FileExists(path)) throw InputError(path, "missing scan file");
  LaserScan s;
  bool first = true;
  ForEachNumberLine(path, [&](int n, const std::vector<double>& v, const std::string& line) {
    if (first && line.find('x') != std::string::npos) {  // resolution header "360 x 225"
      first = false;
      int a = 0, b = 0;
      if (std::sscanf(line.c_str(), "%d x %d", &a, &b) == 2 && a > 0) s.line_length = a;
      return;
    }
    first = false;
    if (v.size() < 3) throw InputError(path, fmt::format("line {}: expected 'x y z'", n));
    const Eigen::Vector3d p_cm(v[0], v[1], v[2]);
    const bool valid =
        std::abs(p_cm.norm() - kUosNoReturnRangeCm) > kUosNoReturnToleranceCm && std::isfinite(p_cm.norm());
    PushPoint(&s, (0.01 * (kFlipY * p_cm)).cast<float>(), valid);
    if (v.size() >= 4) s.intensity.push_back(static_cast<float>(v[3]));
  });
  if (!s.intensity.empty() && s.intensity.size() != s.points.size()) s.intensity.clear();
  s.width = static_cast<int>(s.points.size());
  return s;
}

void WriteUosScan(const std::string& path, const LaserScan& scan) {
  std::string out;
  if (scan.line_length > 0)
    out += fmt::format("{} x {}\n", scan.line_length, static_cast<int>(scan.points.size()) / scan.line_length - 1);
  for (size_t i = 0; i < scan.points.size(); ++i) {
    Eigen::Vector3d p = 100.0 * (kFlipY * scan.points[i].cast<double>());
    if (!scan.valid[i]) p = kUosNoReturnRangeCm * (p.norm() > 0 ? p.normalized() : Eigen::Vector3d::UnitZ());
    out += fmt::format("{:.6g} {:.6g} {:.6g}\n", p.x(), p.y(), p.z());
  }
  WriteFileAtomic(path, out);
}

LaserScan ReadKittiBin(const std::string& path) {
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  if (bytes.size() % 16 != 0) throw InputError(path, "size is not a multiple of 16 bytes (float32 x y z r)");
  LaserScan s;
  const size_t n = bytes.size() / 16;
  s.points.reserve(n);
  s.valid.reserve(n);
  s.intensity.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    float v[4];
    std::memcpy(v, bytes.data() + 16 * i, 16);
    const Eigen::Vector3f p(v[0], v[1], v[2]);
    PushPoint(&s, p, Finite(p));
    s.intensity.push_back(v[3]);
  }
  s.width = static_cast<int>(n);
  return s;
}

LaserScan ReadXyzText(const std::string& path) {
  if (!FileExists(path)) throw InputError(path, "missing point file");
  LaserScan s;
  bool all_intensity = true;
  std::vector<float> intensity;
  ForEachNumberLine(path, [&](int n, const std::vector<double>& v, const std::string&) {
    if (v.size() < 3) throw InputError(path, fmt::format("line {}: expected 'x y z [intensity]'", n));
    const Eigen::Vector3f p(v[0], v[1], v[2]);
    PushPoint(&s, p, Finite(p));
    if (v.size() >= 4)
      intensity.push_back(static_cast<float>(v[3]));
    else
      all_intensity = false;
  });
  if (all_intensity && intensity.size() == s.points.size()) s.intensity = std::move(intensity);
  s.width = static_cast<int>(s.points.size());
  return s;
}

// The PCD header is the file's start: comment or keyword lines up to DATA, FIELDS among them. PCL
// 1.13 SEGVs on a valid header preceded by other bytes (laser_scan_fuzz), so nothing else passes.
[[maybe_unused]] static bool PcdHeaderLinesValid(const std::string& head) {
  static const char* const kKeys[] = {"VERSION", "FIELDS", "SIZE",      "TYPE",  "COUNT",
                                      "WIDTH",   "HEIGHT", "VIEWPOINT", "POINTS"};
  bool fields = false;
  for (size_t at = 0; at < head.size();) {
    const size_t end = head.find('\n', at);
    if (end == std::string::npos) return false;  // no DATA line within the first 4 KB
    std::string line = head.substr(at, end - at);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string key = line.substr(0, line.find(' '));
    if (key == "DATA") return fields;
    bool known = line.empty() || line[0] == '#';
    for (const char* k : kKeys) known = known || key == k;
    if (!known) return false;
    fields = fields || key == "FIELDS";
    at = end + 1;
  }
  return false;
}

// The PLY header: "ply", then format / element / property / comment / obj_info lines up to
// end_header, list properties only in a face element. PCL 1.13's PLYReader asserts (aborts) on a
// list property of the vertex element (laser_scan_fuzz).
[[maybe_unused]] static bool PlyHeaderLinesValid(const std::string& head) {
  if (head.rfind("ply\n", 0) != 0 && head.rfind("ply\r\n", 0) != 0) return false;
  std::string element;
  for (size_t at = head.find('\n') + 1; at < head.size();) {
    const size_t end = head.find('\n', at);
    if (end == std::string::npos) return false;  // no end_header within the first 4 KB
    std::string line = head.substr(at, end - at);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string key, a, b;
    words >> key >> a >> b;
    if (key == "end_header") return true;
    if (key == "element") {
      element = a;
    } else if (key == "property") {
      if (a == "list" && element != "face") return false;
    } else if (key != "format" && key != "comment" && key != "obj_info") {
      return false;
    }
    at = end + 1;
  }
  return false;
}

LaserScan ReadPclCloud(const std::string& path) {
  if (!FileExists(path)) throw InputError(path, "missing point cloud");
#ifndef RECON_SOURCES_WITH_PCL
  throw InputError(path, ".pcd and .ply scans need the build with PCL (RECON_WITH_PCL=ON)");
#else
  pcl::PCLPointCloud2 c;
  const std::string ext = LowerExtension(path);
  // PCL 1.13's PCDReader crashes on a file without a PCD header: check the header ourselves first.
  {
    std::ifstream in(path, std::ios::binary);
    std::string head(4096, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<size_t>(in.gcount()));
    const bool ok = ext == ".pcd" ? PcdHeaderLinesValid(head) : PlyHeaderLinesValid(head);
    if (!ok) throw InputError(path, "not a " + ext.substr(1) + " file (no header)");
  }
  int rc = -1;
  if (ext == ".pcd") {
    pcl::PCDReader r;
    rc = r.read(path, c);
  } else if (ext == ".ply") {
    pcl::PLYReader r;
    rc = r.read(path, c);
  } else {
    throw InputError(path, "not a .pcd or .ply file");
  }
  if (rc < 0) throw InputError(path, "PCL cannot read the point cloud");
  const pcl::PCLPointField *fx = FindField(c, "x"), *fy = FindField(c, "y"), *fz = FindField(c, "z");
  if (!fx || !fy || !fz) throw InputError(path, "point cloud without x y z fields");
  const pcl::PCLPointField* fi = FindField(c, "intensity");
  const pcl::PCLPointField* fr = FindField(c, "ring");
  const size_t n = static_cast<size_t>(c.width) * c.height;
  if (c.data.size() < n * c.point_step) throw InputError(path, "point data shorter than width x height");
  LaserScan s;
  s.points.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f p(FieldValue(c, *fx, i), FieldValue(c, *fy, i), FieldValue(c, *fz, i));
    PushPoint(&s, p, Finite(p));
    if (fi) s.intensity.push_back(static_cast<float>(FieldValue(c, *fi, i)));
    if (fr) s.ring.push_back(static_cast<int>(FieldValue(c, *fr, i)));
  }
  s.width = static_cast<int>(c.width);
  s.height = static_cast<int>(c.height);
  if (s.height <= 1) {
    s.height = 1;
    s.width = static_cast<int>(n);
  }
  return s;
#endif
}

// Memory of a cloud, bytes: at most 4 x its file. A point takes 21 bytes here (position, valid,
// intensity, ring) and at least 6 bytes in a text file ("0 0 0\n") or 12 in a binary one, which
// PCL's readers hold once more as their own blob and cloud while converting.
constexpr uint64_t kCloudBytesPerFileByte = 4;

LaserScan ReadLaserScan(const std::string& path) {
  const std::string ext = LowerExtension(path);
  RequireMemory(FileSizeBytes(path) * kCloudBytesPerFileByte, "reading the laser cloud " + path + " (4 x its size)");
  if (ext == ".3d") return ReadUosScan(path);
  if (ext == ".bin") return ReadKittiBin(path);
  if (ext == ".xyz" || ext == ".txt" || ext == ".pts") return ReadXyzText(path);
  if (ext == ".pcd" || ext == ".ply") return ReadPclCloud(path);
  throw InputError(path, "unknown scan format '" + ext + "' (.3d, .bin, .xyz, .txt, .pts, .pcd, .ply)");
}

Rigid3d UosMatrixToRigid(const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d R = kFlipY * m.topLeftCorner<3, 3>() * kFlipY;
  const Eigen::Vector3d t = 0.01 * (kFlipY * m.topRightCorner<3, 1>());
  return Rigid3d(R, t);
}

Rigid3d ReadUosPoseFile(const std::string& path) {
  std::vector<double> v;
  ForEachNumberLine(
      path, [&](int, const std::vector<double>& n, const std::string&) { v.insert(v.end(), n.begin(), n.end()); });
  if (v.size() < 6) throw InputError(path, "expected 'x y z' and 'theta_x theta_y theta_z' (cm, degrees)");
  const double d = M_PI / 180.0;
  // slam6d EulerToMatrix4: R = Rx(theta_x) Ry(theta_y) Rz(theta_z).
  const Eigen::Matrix3d R =
      (Eigen::AngleAxisd(v[3] * d, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(v[4] * d, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(v[5] * d, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = R;
  m.topRightCorner<3, 1>() = Eigen::Vector3d(v[0], v[1], v[2]);
  return UosMatrixToRigid(m);
}

Rigid3d ReadUosFramesFile(const std::string& path) {
  std::vector<double> last;
  ForEachNumberLine(path, [&](int n, const std::vector<double>& v, const std::string&) {
    if (v.size() < 16) throw InputError(path, fmt::format("line {}: expected 16 matrix entries and a type flag", n));
    last = v;
  });
  if (last.empty()) throw InputError(path, "no transformation in the .frames file");
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i % 4, i / 4) = last[i];  // OpenGL column-major
  return UosMatrixToRigid(m);
}

SessionSource OpenUosFolder(const std::string& root) {
  SessionSource s = LaserSessionOf("uos", root, FilesWithExtensions(root, {".3d"}));
  std::optional<Rigid3d> ref0, odo0;
  for (auto& f : s.frames) {
    const std::string stem = (fs::path(f.scan_path).parent_path() / fs::path(f.scan_path).stem()).string();
    if (FileExists(stem + ".frames")) f.world_from_cam = ReadUosFramesFile(stem + ".frames");
    if (FileExists(stem + ".pose")) f.odometry_world_from_cam = ReadUosPoseFile(stem + ".pose");
  }
  // The first scan is the world: re-base both pose lists on their first entry.
  const auto rebase = [&](auto member) {
    std::optional<Rigid3d> first_inv;
    for (auto& f : s.frames) {
      auto& p = f.*member;
      if (!p) continue;
      if (!first_inv) first_inv = p->Inverse();
      p = *first_inv * *p;
    }
  };
  rebase(&FrameRecord::world_from_cam);
  rebase(&FrameRecord::odometry_world_from_cam);
  s.has_ground_truth =
      std::any_of(s.frames.begin(), s.frames.end(), [](const FrameRecord& f) { return f.world_from_cam.has_value(); });
  return s;
}

SessionSource OpenCloudFolder(const std::string& root) {
  return LaserSessionOf("clouds", root, FilesWithExtensions(root, {".pcd", ".ply", ".xyz", ".txt", ".bin"}));
}

SessionSource OpenPointsFolder(const std::string& root) {
  return LaserSessionOf("points", root, FilesWithExtensions(root, {".txt", ".xyz", ".pts"}));
}

LaserScan LoadScan(const SessionSource& session, const FrameRecord& frame) {
  if (session.type == "points") return ReadXyzText(frame.scan_path);
  return ReadLaserScan(frame.scan_path);
}

}  // namespace recon
