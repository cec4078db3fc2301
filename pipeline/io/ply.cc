#include "pipeline/io/ply.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "PLY I/O assumes a little-endian host");

namespace recon {
namespace {

constexpr size_t kMaxHeaderBytes = 64 * 1024;

struct Layout {
  bool normals = false;
  bool colors = false;
  size_t VertexBytes() const { return 12 + (normals ? 12 : 0) + (colors ? 3 : 0); }
};

std::string Header(size_t num_vertices, size_t num_faces, bool with_faces, const Layout& l,
                   const std::string& comment) {
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\n";
  h << "comment rgbd-recon " << RECON_VERSION << ", metres, world frame\n";
  if (!comment.empty()) {
    std::istringstream lines(comment);
    std::string line;
    while (std::getline(lines, line)) h << "comment " << line << "\n";
  }
  h << "element vertex " << num_vertices << "\n";
  h << "property float x\nproperty float y\nproperty float z\n";
  if (l.normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  if (l.colors) h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (with_faces) h << "element face " << num_faces << "\nproperty list uchar int vertex_indices\n";
  h << "end_header\n";
  return h.str();
}

void AppendVertices(std::string* out, const std::vector<Eigen::Vector3f>& p, const std::vector<Eigen::Vector3f>& n,
                    const std::vector<std::array<uint8_t, 3>>& c, const Layout& l) {
  const size_t stride = l.VertexBytes();
  const size_t base = out->size();
  out->resize(base + stride * p.size());
  char* dst = &(*out)[base];
  for (size_t i = 0; i < p.size(); ++i) {
    std::memcpy(dst, p[i].data(), 12);
    dst += 12;
    if (l.normals) {
      std::memcpy(dst, n[i].data(), 12);
      dst += 12;
    }
    if (l.colors) {
      std::memcpy(dst, c[i].data(), 3);
      dst += 3;
    }
  }
}

Layout LayoutOf(size_t n, const std::vector<Eigen::Vector3f>& normals,
                const std::vector<std::array<uint8_t, 3>>& colors) {
  RECON_CHECK(normals.empty() || normals.size() == n);
  RECON_CHECK(colors.empty() || colors.size() == n);
  Layout l;
  l.normals = !normals.empty();
  l.colors = !colors.empty();
  return l;
}

struct ParsedPly {
  Layout layout;
  size_t num_vertices = 0;
  size_t num_faces = 0;
  bool has_faces = false;
  std::string data;  // everything after end_header
};

// The header's elements and the vertex properties it declares ("float x", ...), in order.
struct PlyHeader {
  size_t num_vertices = 0;
  size_t num_faces = 0;
  bool has_faces = false;
  std::vector<std::string> vertex_props;
};

PlyHeader ParseHeader(const std::string& path, const std::string& text) {
  PlyHeader out;
  std::istringstream header(text);
  std::string line;
  std::string current;  // element being declared
  bool format_ok = false;
  int line_no = 0;
  while (std::getline(header, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    auto bad = [&](const std::string& why) {
      return InputError(path, "header line " + std::to_string(line_no) + " '" + line + "': " + why);
    };
    if (line_no == 1) continue;  // "ply", checked by the caller
    if (word == "comment" || word == "obj_info" || word.empty()) continue;
    if (word == "format") {
      std::string fmt, ver;
      ls >> fmt >> ver;
      if (fmt != "binary_little_endian") throw bad("only binary_little_endian is supported");
      format_ok = true;
    } else if (word == "element") {
      std::string name;
      long long count = -1;
      ls >> name >> count;
      if (!ls || count < 0) throw bad("malformed element line");
      if (name == "vertex" && current.empty()) {
        out.num_vertices = static_cast<size_t>(count);
      } else if (name == "face" && current == "vertex") {
        out.num_faces = static_cast<size_t>(count);
        out.has_faces = true;
      } else {
        throw bad("unexpected element (expected 'vertex' then optionally 'face')");
      }
      current = name;
    } else if (word == "property") {
      std::string type;
      ls >> type;
      if (current == "vertex") {
        std::string name;
        ls >> name;
        out.vertex_props.push_back(type + " " + name);
      } else if (current == "face") {
        std::string count_type, index_type, name;
        ls >> count_type >> index_type >> name;
        if (type != "list" || (count_type != "uchar" && count_type != "uint8") ||
            (index_type != "int" && index_type != "int32") || name != "vertex_indices")
          throw bad("face property must be 'list uchar int vertex_indices'");
      } else {
        throw bad("property before any element");
      }
    } else {
      throw bad("unknown header keyword");
    }
  }
  if (!format_ok) throw InputError(path, "header has no 'format binary_little_endian 1.0' line");
  if (current.empty()) throw InputError(path, "header declares no vertex element");
  return out;
}

// The vertex layout this reader supports: x y z, then optionally nx ny nz, then red green blue.
Layout LayoutOf(const std::string& path, const std::vector<std::string>& vertex_props) {
  const std::vector<std::string> xyz = {"float x", "float y", "float z"};
  const std::vector<std::string> nxyz = {"float nx", "float ny", "float nz"};
  const std::vector<std::string> rgb = {"uchar red", "uchar green", "uchar blue"};
  size_t k = 0;
  auto take = [&](const std::vector<std::string>& group) {
    if (k + group.size() > vertex_props.size()) return false;
    for (size_t i = 0; i < group.size(); ++i)
      if (vertex_props[k + i] != group[i]) return false;
    k += group.size();
    return true;
  };
  if (!take(xyz)) throw InputError(path, "vertex properties must start with 'float x, y, z'");
  Layout layout;
  layout.normals = take(nxyz);
  layout.colors = take(rgb);
  if (k != vertex_props.size())
    throw InputError(
        path, "unsupported vertex property '" + vertex_props[k] + "' (expected x y z [nx ny nz] [red green blue])");
  return layout;
}

ParsedPly Parse(const std::string& path) {
  const std::string all = ReadFileToString(path);
  const std::string kEnd = "end_header\n";
  const size_t end = all.find(kEnd);
  if (all.compare(0, 4, "ply\n") != 0) throw InputError(path, "not a PLY file (no 'ply' magic line)");
  if (end == std::string::npos || end > kMaxHeaderBytes)
    throw InputError(path, "truncated or corrupt PLY header (no 'end_header' line in the first 64 KiB)");

  const PlyHeader header = ParseHeader(path, all.substr(0, end));
  ParsedPly out;
  out.num_vertices = header.num_vertices;
  out.num_faces = header.num_faces;
  out.has_faces = header.has_faces;
  out.layout = LayoutOf(path, header.vertex_props);
  out.data = all.substr(end + kEnd.size());
  const size_t vertex_bytes = out.num_vertices * out.layout.VertexBytes();
  const size_t face_bytes = out.num_faces * 13;  // 1 count byte + 3 int32 (triangles only)
  const size_t expected = vertex_bytes + face_bytes;
  if (out.data.size() < expected)
    throw InputError(path, "truncated: header declares " + std::to_string(out.num_vertices) + " vertices and " +
                               std::to_string(out.num_faces) + " faces (" + std::to_string(expected) +
                               " bytes of data), file has " + std::to_string(out.data.size()) +
                               " bytes after the header");
  if (out.data.size() > expected)
    throw InputError(path, "corrupt: " + std::to_string(out.data.size() - expected) +
                               " unexpected trailing bytes after the declared data (or non-triangle faces)");
  return out;
}

void DecodeVertices(const ParsedPly& ply, std::vector<Eigen::Vector3f>* p, std::vector<Eigen::Vector3f>* n,
                    std::vector<std::array<uint8_t, 3>>* c) {
  const size_t num = ply.num_vertices;
  p->resize(num);
  n->assign(ply.layout.normals ? num : 0, Eigen::Vector3f::Zero());
  c->assign(ply.layout.colors ? num : 0, {0, 0, 0});
  const char* src = ply.data.data();
  for (size_t i = 0; i < num; ++i) {
    std::memcpy((*p)[i].data(), src, 12);
    src += 12;
    if (ply.layout.normals) {
      std::memcpy((*n)[i].data(), src, 12);
      src += 12;
    }
    if (ply.layout.colors) {
      std::memcpy((*c)[i].data(), src, 3);
      src += 3;
    }
  }
}

}  // namespace

void WritePly(const std::string& path, const PointCloud& cloud, const std::string& comment) {
  const Layout l = LayoutOf(cloud.points.size(), cloud.normals, cloud.colors_rgb);
  std::string data = Header(cloud.points.size(), 0, false, l, comment);
  AppendVertices(&data, cloud.points, cloud.normals, cloud.colors_rgb, l);
  WriteFileAtomic(path, data);
}

void WritePly(const std::string& path, const TriangleMesh& mesh, const std::string& comment) {
  const Layout l = LayoutOf(mesh.vertices.size(), mesh.normals, mesh.colors_rgb);
  std::string data = Header(mesh.vertices.size(), mesh.triangles.size(), true, l, comment);
  AppendVertices(&data, mesh.vertices, mesh.normals, mesh.colors_rgb, l);
  const size_t base = data.size();
  data.resize(base + 13 * mesh.triangles.size());
  char* dst = &data[base];
  for (const auto& t : mesh.triangles) {
    for (int32_t idx : t) RECON_CHECK(idx >= 0 && static_cast<size_t>(idx) < mesh.vertices.size());
    *dst++ = 3;
    std::memcpy(dst, t.data(), 12);
    dst += 12;
  }
  WriteFileAtomic(path, data);
}

void WritePcd(const std::string& path, const PointCloud& cloud, const std::string& comment) {
  const size_t n = cloud.points.size();
  const bool normals = !cloud.normals.empty(), colours = !cloud.colors_rgb.empty();
  RECON_CHECK(!normals || cloud.normals.size() == n);
  RECON_CHECK(!colours || cloud.colors_rgb.size() == n);
  std::string fields = "x y z", size = "4 4 4", type = "F F F", count = "1 1 1";
  if (normals) fields += " normal_x normal_y normal_z", size += " 4 4 4", type += " F F F", count += " 1 1 1";
  if (colours) fields += " rgb", size += " 4", type += " U", count += " 1";
  std::string data = "# .PCD v0.7 - Point Cloud Data file format\n";
  if (!comment.empty()) data += "# " + comment + "\n";
  data += "VERSION 0.7\nFIELDS " + fields + "\nSIZE " + size + "\nTYPE " + type + "\nCOUNT " + count + "\nWIDTH " +
          std::to_string(n) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(n) + "\nDATA binary\n";
  const size_t stride = 12 + (normals ? 12 : 0) + (colours ? 4 : 0);
  const size_t base = data.size();
  data.resize(base + stride * n);
  char* dst = &data[base];
  for (size_t i = 0; i < n; ++i) {
    std::memcpy(dst, cloud.points[i].data(), 12), dst += 12;
    if (normals) std::memcpy(dst, cloud.normals[i].data(), 12), dst += 12;
    if (colours) {
      const auto& c = cloud.colors_rgb[i];
      const uint32_t rgb = (uint32_t(c[0]) << 16) | (uint32_t(c[1]) << 8) | uint32_t(c[2]);
      std::memcpy(dst, &rgb, 4), dst += 4;
    }
  }
  WriteFileAtomic(path, data);
}

size_t DropPointsWithoutNormal(PointCloud* cloud) {
  if (cloud->normals.empty()) return 0;
  size_t kept = 0;
  for (size_t i = 0; i < cloud->points.size(); ++i) {
    if (cloud->normals[i].squaredNorm() == 0.0f) continue;
    cloud->points[kept] = cloud->points[i];
    cloud->normals[kept] = cloud->normals[i];
    if (!cloud->colors_rgb.empty()) cloud->colors_rgb[kept] = cloud->colors_rgb[i];
    ++kept;
  }
  const size_t dropped = cloud->points.size() - kept;
  cloud->points.resize(kept);
  cloud->normals.resize(kept);
  if (!cloud->colors_rgb.empty()) cloud->colors_rgb.resize(kept);
  return dropped;
}

PointCloud ReadPlyPointCloud(const std::string& path) {
  ParsedPly ply = Parse(path);
  PointCloud cloud;
  DecodeVertices(ply, &cloud.points, &cloud.normals, &cloud.colors_rgb);
  return cloud;
}

TriangleMesh ReadPlyMesh(const std::string& path) {
  ParsedPly ply = Parse(path);
  TriangleMesh mesh;
  DecodeVertices(ply, &mesh.vertices, &mesh.normals, &mesh.colors_rgb);
  mesh.triangles.resize(ply.num_faces);
  const char* src = ply.data.data() + ply.num_vertices * ply.layout.VertexBytes();
  for (size_t f = 0; f < ply.num_faces; ++f) {
    if (static_cast<uint8_t>(*src) != 3)
      throw InputError(path, "face " + std::to_string(f) + " has " + std::to_string(static_cast<uint8_t>(*src)) +
                                 " vertices; only triangles are supported");
    ++src;
    std::memcpy(mesh.triangles[f].data(), src, 12);
    src += 12;
    for (int32_t idx : mesh.triangles[f])
      if (idx < 0 || static_cast<size_t>(idx) >= ply.num_vertices)
        throw InputError(path, "face " + std::to_string(f) + " references vertex " + std::to_string(idx) + " of " +
                                   std::to_string(ply.num_vertices));
  }
  return mesh;
}

}  // namespace recon
