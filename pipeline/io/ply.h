// Binary little-endian PLY for the fused map: coloured point clouds with normals and triangle meshes.
//
// Layout written (and the only layouts read back):
//   element vertex N: property float x, y, z       (metres, world frame)
//                     property float nx, ny, nz    (unit normals; omitted when `normals` is empty)
//                     property uchar red, green, blue  (omitted when `colors_rgb` is empty)
//   element face M:   property list uchar int vertex_indices   (meshes only; triangles)
// Colours are stored R, G, B (PLY order), not OpenCV's BGR. Readable by MeshLab, CloudCompare,
// Open3D and PCL.
//
// Writers are atomic (WriteFileAtomic, file_util.h): a temporary file is renamed over `path`, so a
// reader never sees a half-written map. Readers validate the header and the file size and throw
// recon::InputError(path, reason) on anything else (truncated data, unknown layout, bad indices).
// All functions are thread safe (no shared state); concurrent writes to the same path are not.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace recon {

// A point cloud; `normals` and `colors_rgb` are empty or have points.size() entries.
struct PointCloud {
  std::vector<Eigen::Vector3f> points;             // metres
  std::vector<Eigen::Vector3f> normals;            // unit length, or zero when unknown
  std::vector<std::array<uint8_t, 3>> colors_rgb;  // R, G, B
  size_t size() const { return points.size(); }
};

// An indexed triangle mesh; per-vertex `normals` and `colors_rgb` are empty or have vertices.size()
// entries. Triangles are counter-clockwise seen from the side the normals point to.
struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;  // metres
  std::vector<Eigen::Vector3f> normals;
  std::vector<std::array<uint8_t, 3>> colors_rgb;  // R, G, B
  std::vector<std::array<int32_t, 3>> triangles;   // indices into vertices
};

// Throw OutputError(path, reason) when the file cannot be written or renamed, and RECON_CHECK-abort
// when the attribute arrays have inconsistent sizes (a bug in the caller).
void WritePly(const std::string& path, const PointCloud& cloud, const std::string& comment = "");
void WritePly(const std::string& path, const TriangleMesh& mesh, const std::string& comment = "");

// Point clouds as binary PCD v0.7 (PCL, Open3D, CloudCompare): FIELDS x y z [normal_x normal_y
// normal_z] [rgb], float32 each but rgb, a uint32 0x00RRGGBB (PCL's packed colour); unorganised
// (WIDTH = N, HEIGHT = 1); the comment as a "# " line. Same failure behaviour as WritePly.
void WritePcd(const std::string& path, const PointCloud& cloud, const std::string& comment = "");

// Removes the points whose normal is zero (unknown: the normals of their voxel cancelled), so a
// map with normals has only unit normals (tools that shade or orient by normal choke on zero
// ones). Returns the number removed; a cloud without normals is left as it is.
size_t DropPointsWithoutNormal(PointCloud* cloud);

// Read a file written by WritePly. ReadPlyPointCloud ignores a face element if present;
// ReadPlyMesh accepts a file without faces (0 triangles).
PointCloud ReadPlyPointCloud(const std::string& path);
TriangleMesh ReadPlyMesh(const std::string& path);

}  // namespace recon
