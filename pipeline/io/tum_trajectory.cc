#include "pipeline/io/tum_trajectory.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fmt/format.h>

#include <algorithm>
#include <iterator>
#include <fstream>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {

std::vector<StampedPose> ReadTumTrajectory(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open TUM trajectory file");
  std::vector<StampedPose> poses;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();  // files written on Windows
    size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    double v[8];
    int n = 0;
    const char* p = line.c_str() + first;
    while (*p != '\0') {
      while (*p == ' ' || *p == '\t' || *p == ',') ++p;
      if (*p == '\0') break;
      if (n == 8)
        throw InputError(path, "line " + std::to_string(line_no) +
                                   ": more than 8 values (expected 'timestamp tx ty tz qx qy qz qw')");
      char* end = nullptr;
      errno = 0;
      const double x = std::strtod(p, &end);
      if (end == p || (*end != '\0' && *end != ' ' && *end != '\t' && *end != ','))
        throw InputError(path, "line " + std::to_string(line_no) + ": not a number: '" +
                                   std::string(p, std::min<size_t>(std::strlen(p), 32)) + "'");
      if (!std::isfinite(x) || errno == ERANGE)
        throw InputError(path,
                         "line " + std::to_string(line_no) + ": value " + std::to_string(n + 1) + " is not finite");
      v[n++] = x;
      p = end;
    }
    if (n != 8)
      throw InputError(path, "line " + std::to_string(line_no) + ": " + std::to_string(n) +
                                 " values, expected 8 ('timestamp tx ty tz qx qy qz qw')");
    // File order x y z w; Eigen's constructor takes w first.
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    const double norm = q.norm();
    if (!(norm > 1e-12)) throw InputError(path, "line " + std::to_string(line_no) + ": quaternion has zero norm");
    StampedPose sp;
    sp.timestamp_s = v[0];
    sp.world_from_cam = Rigid3d(q, Eigen::Vector3d(v[1], v[2], v[3]));  // normalises
    poses.push_back(sp);
  }
  if (in.bad()) throw InputError(path, "read error");
  return poses;
}

std::string FormatTumTrajectory(const std::vector<StampedPose>& poses, const std::string& header_comment) {
  std::string out;
  if (!header_comment.empty()) {
    std::istringstream hs(header_comment);
    std::string l;
    while (std::getline(hs, l)) out += "# " + l + "\n";
  }
  out += "# timestamp tx ty tz qx qy qz qw\n";
  for (const StampedPose& sp : poses) {
    const Eigen::Vector3d& t = sp.world_from_cam.translation;
    const Eigen::Quaterniond& q = sp.world_from_cam.rotation;
    fmt::format_to(std::back_inserter(out), "{:.6f} {:.10f} {:.10f} {:.10f} {:.12f} {:.12f} {:.12f} {:.12f}\n",
                   sp.timestamp_s, t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
  }
  return out;
}

void WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses,
                        const std::string& header_comment) {
  WriteFileAtomic(path, FormatTumTrajectory(poses, header_comment));
}

}  // namespace recon
