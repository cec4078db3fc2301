#include "pipeline/optim/g2o.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <fmt/format.h>
#include <cstdlib>
#include <map>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {
namespace {

constexpr const char* kHeader = "# rgbd-recon pose graph v1";
constexpr const char* kLoopMark = "# recon:loop";

using Matrix6d = Eigen::Matrix<double, 6, 6>;

Matrix6d ScaleRotation(const Matrix6d& m, double d) {
  Eigen::Matrix<double, 6, 1> v;
  v << 1, 1, 1, d, d, d;
  return v.asDiagonal() * m * v.asDiagonal();
}

void AppendNumber(std::string* out, double x) {
  *out += fmt::format(" {:.17g}", x + 0.0);  // + 0.0 turns -0 into 0
}

std::vector<std::string> SplitWhitespace(const std::string& line) {
  std::vector<std::string> tok;
  std::istringstream is(line);
  std::string w;
  while (is >> w) tok.push_back(w);
  return tok;
}

struct LineParser {
  const std::string& path;
  int line_no;
  [[noreturn]] void Fail(const std::string& why) const {
    throw InputError(path, "line " + std::to_string(line_no) + ": " + why);
  }
  double Number(const std::string& s) const {
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0' || errno == ERANGE) Fail("'" + s + "' is not a number");
    if (!std::isfinite(v)) Fail("'" + s + "' is not finite");
    return v;
  }
  int64_t Id(const std::string& s) const {
    errno = 0;
    char* end = nullptr;
    const long long v = std::strtoll(s.c_str(), &end, 10);
    if (end == s.c_str() || *end != '\0' || errno == ERANGE || v < 0)
      Fail("'" + s + "' is not a non-negative integer id");
    return static_cast<int64_t>(v);
  }
  Rigid3d Pose(const std::vector<std::string>& tok, size_t first) const {
    double v[7];
    for (int k = 0; k < 7; ++k) v[k] = Number(tok[first + k]);
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // Eigen's constructor order is (w, x, y, z)
    if (!(q.norm() > 1e-12)) Fail("quaternion has zero norm");
    return Rigid3d(q, Eigen::Vector3d(v[0], v[1], v[2]));
  }
};

}  // namespace

std::vector<PoseGraphEdge> EdgesAsSolved(const std::vector<PoseGraphEdge>& edges,
                                         const std::vector<PoseGraphEdgeResult>& results) {
  RECON_CHECK(edges.size() == results.size());
  std::vector<PoseGraphEdge> out;
  out.reserve(edges.size());
  for (size_t k = 0; k < edges.size(); ++k) {
    if (edges[k].kind == PoseGraphEdge::kLoop && !results[k].active) continue;
    out.push_back(edges[k]);
    out.back().information *= results[k].switch_value * results[k].switch_value;
  }
  return out;
}

std::string FormatG2o(const std::vector<Rigid3d>& poses, const std::vector<PoseGraphEdge>& edges,
                      frame_id_t fixed_frame, const G2oWriteOptions& options) {
  std::string out = options.header_and_loop_marks ? std::string(kHeader) + "\n" : std::string();
  out.reserve(poses.size() * 120 + edges.size() * 500);
  auto append_pose = [&](const Rigid3d& p) {
    for (int k = 0; k < 3; ++k) AppendNumber(&out, p.translation[k]);
    const Eigen::Vector4d c = p.rotation.coeffs();  // x y z w
    for (int k = 0; k < 4; ++k) AppendNumber(&out, c[k]);
  };
  for (size_t f = 0; f < poses.size(); ++f) {
    out += "VERTEX_SE3:QUAT " + std::to_string(f);
    append_pose(poses[f]);
    out += "\n";
  }
  if (options.fix && fixed_frame < poses.size()) out += "FIX " + std::to_string(fixed_frame) + "\n";
  for (const PoseGraphEdge& e : edges) {
    if (options.header_and_loop_marks && e.kind == PoseGraphEdge::kLoop) out += std::string(kLoopMark) + "\n";
    out += "EDGE_SE3:QUAT " + std::to_string(e.i) + " " + std::to_string(e.j);
    append_pose(e.j_from_i.Inverse());
    const Matrix6d info = ScaleRotation(e.information, 2.0);
    for (int r = 0; r < 6; ++r)
      for (int c = r; c < 6; ++c) AppendNumber(&out, info(r, c));
    out += "\n";
  }
  return out;
}

void WriteG2o(const std::string& path, const std::vector<Rigid3d>& poses, const std::vector<PoseGraphEdge>& edges,
              frame_id_t fixed_frame) {
  WriteFileAtomic(path, FormatG2o(poses, edges, fixed_frame));
}

namespace {

// The elements of a g2o file as written, with their line numbers; ids not yet resolved.
struct RawG2o {
  struct Edge {
    int64_t a, b;
    Rigid3d i_from_j;
    Matrix6d info_g2o;
    bool loop_mark;
    int line_no;
  };
  std::map<int64_t, Rigid3d> vertices;
  std::map<int64_t, int> vertex_line;
  std::vector<Edge> edges;
  std::vector<std::pair<int64_t, int>> fixes;
  bool ours = false;  // written by FormatG2o (loop edges marked)
};

RawG2o ParseG2oLines(const std::string& text, const std::string& path) {
  RawG2o raw;
  std::map<int64_t, Rigid3d>& vertices = raw.vertices;
  std::map<int64_t, int>& vertex_line = raw.vertex_line;
  bool& ours = raw.ours;
  bool pending_loop = false;
  std::istringstream is(text);
  std::string line;
  int line_no = 0;
  while (std::getline(is, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    LineParser lp{path, line_no};
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    if (line[first] == '#') {
      const std::string trimmed = line.substr(first, line.find_last_not_of(" \t") + 1 - first);
      if (trimmed == kHeader) ours = true;
      if (trimmed == kLoopMark) pending_loop = true;
      continue;
    }
    const std::vector<std::string> tok = SplitWhitespace(line);
    const std::string& tag = tok[0];
    if (tag == "VERTEX_SE3:QUAT") {
      if (tok.size() != 9)
        lp.Fail("VERTEX_SE3:QUAT needs 8 fields (id x y z qx qy qz qw), got " + std::to_string(tok.size() - 1));
      const int64_t id = lp.Id(tok[1]);
      if (vertices.count(id))
        lp.Fail("duplicate vertex id " + std::to_string(id) + " (first on line " + std::to_string(vertex_line[id]) +
                ")");
      vertices[id] = lp.Pose(tok, 2);
      vertex_line[id] = line_no;
    } else if (tag == "EDGE_SE3:QUAT") {
      if (tok.size() != 31)
        lp.Fail("EDGE_SE3:QUAT needs 30 fields (i j x y z qx qy qz qw + 21 information entries), got " +
                std::to_string(tok.size() - 1));
      RawG2o::Edge e;
      e.a = lp.Id(tok[1]);
      e.b = lp.Id(tok[2]);
      if (e.a == e.b) lp.Fail("edge connects vertex " + std::to_string(e.a) + " to itself");
      e.i_from_j = lp.Pose(tok, 3);
      size_t k = 10;
      for (int r = 0; r < 6; ++r)
        for (int c = r; c < 6; ++c) e.info_g2o(r, c) = e.info_g2o(c, r) = lp.Number(tok[k++]);
      e.loop_mark = pending_loop;
      e.line_no = line_no;
      raw.edges.push_back(e);
    } else if (tag == "FIX") {
      if (tok.size() != 2) lp.Fail("FIX needs 1 field (id), got " + std::to_string(tok.size() - 1));
      raw.fixes.emplace_back(lp.Id(tok[1]), line_no);
    } else {
      lp.Fail("unsupported element '" + tag + "' (only VERTEX_SE3:QUAT, EDGE_SE3:QUAT, FIX)");
    }
    pending_loop = false;
  }
  return raw;
}

// Vertex ids become frame indices (ascending id order); g2o edges (i_from_j, half-angle rotation
// information) become ours.
G2oGraph ResolveG2o(const RawG2o& raw, const std::string& path) {
  G2oGraph g;
  std::map<int64_t, frame_id_t> index;
  for (const auto& [id, pose] : raw.vertices) {
    index[id] = static_cast<frame_id_t>(g.vertex_ids.size());
    g.vertex_ids.push_back(id);
    g.world_from_cam.push_back(pose);
  }
  for (const RawG2o::Edge& r : raw.edges) {
    LineParser lp{path, r.line_no};
    const auto ia = index.find(r.a), ib = index.find(r.b);
    if (ia == index.end()) lp.Fail("edge names unknown vertex " + std::to_string(r.a));
    if (ib == index.end()) lp.Fail("edge names unknown vertex " + std::to_string(r.b));
    PoseGraphEdge e;
    e.i = ia->second;
    e.j = ib->second;
    e.j_from_i = r.i_from_j.Inverse();
    e.information = ScaleRotation(r.info_g2o, 0.5);
    const bool loop = raw.ours ? r.loop_mark : std::llabs(r.b - r.a) != 1;
    e.kind = loop ? PoseGraphEdge::kLoop : PoseGraphEdge::kOdometry;
    g.edges.push_back(e);
  }
  for (const auto& [id, ln] : raw.fixes) {
    const auto it = index.find(id);
    if (it == index.end()) LineParser{path, ln}.Fail("FIX names unknown vertex " + std::to_string(id));
    g.fixed_frames.push_back(it->second);
  }
  return g;
}

}  // namespace

G2oGraph ParseG2o(const std::string& text, const std::string& path) {
  return ResolveG2o(ParseG2oLines(text, path), path);
}

G2oGraph ReadG2o(const std::string& path) { return ParseG2o(ReadFileToString(path), path); }

}  // namespace recon
