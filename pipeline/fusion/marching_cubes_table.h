// Marching-cubes case table built at first use from per-face rules (internal header).
//
// Cube corners c = 0..7 sit at offsets (c & 1, (c >> 1) & 1, (c >> 2) & 1). Edge e = 4 * axis + j
// joins corner EdgeCorner(e) and EdgeCorner(e) + (1 << axis). A case index has bit c set when
// corner c is inside (value < 0).
// Construction: on each cube face the sign changes, walked counter-clockwise seen from outside,
// give oriented segments from a (+ to -) crossing to a (- to +) crossing; on a face with four
// crossings the positive corners are cut off (the negative ones connect across the face).
// Because a face's segments depend only on that face's four signs, the two cubes sharing a face
// produce the same segments, so the surface has no cracks. Segments chain into closed polygons,
// oriented so that their normal points to the positive side. A polygon is fanned from an apex
// whose diagonals never join two vertices of a common cube face (such a diagonal could also be a
// diagonal of the neighbouring cube, giving an edge of 4 triangles); if no such apex exists
// the polygon is fanned around an extra centre vertex (kCentroid).
// Thread safe (the table is built once, under the function-local static guard).
#pragma once

#include <array>
#include <cstdint>

namespace recon {
namespace fusion_internal {

constexpr int kCentroid = 12;  // triangle vertex id: centre of the triangle's polygon

struct McCase {
  int num_triangles = 0;
  // Vertex ids: cube edge 0..11, or kCentroid (then centroid_polygon gives which polygon).
  std::array<std::array<int8_t, 3>, 12> triangles{};
  // Per triangle: polygon index (for kCentroid vertices), and per polygon its edges.
  std::array<int8_t, 12> triangle_polygon{};
  int num_polygons = 0;
  std::array<std::array<int8_t, 12>, 4> polygon_edges{};
  std::array<int8_t, 4> polygon_size{};
};

struct McTable {
  std::array<McCase, 256> cases;
  std::array<int8_t, 12> edge_corner{};  // lower corner of each edge
  std::array<int8_t, 12> edge_axis{};
};

const McTable& MarchingCubesTable();

}  // namespace fusion_internal
}  // namespace recon
