#include "pipeline/fusion/marching_cubes_table.h"

#include <vector>

#include "pipeline/core/error.h"

namespace recon {
namespace fusion_internal {
namespace {

struct FaceDef {
  int corners[4];  // counter-clockwise seen from outside the cube
};

// The cube's edges and faces as the case construction needs them.
struct CubeTopology {
  int edge_of[8][8];  // edge joining two corners, -1 if they are not neighbours
  std::vector<FaceDef> faces;
  int edge_faces[12][2];  // the two faces of each edge

  bool ShareFace(int e1, int e2) const {
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j)
        if (edge_faces[e1][i] == edge_faces[e2][j]) return true;
    return false;
  }
};

// Edge numbering (e = 4 * axis + j, header) into t and topo->edge_of.
void BuildEdges(McTable* t, CubeTopology* topo) {
  for (auto& row : topo->edge_of)
    for (int& e : row) e = -1;
  for (int axis = 0; axis < 3; ++axis) {
    int j = 0;
    for (int c = 0; c < 8; ++c) {
      if (c & (1 << axis)) continue;
      const int e = 4 * axis + j++;
      t->edge_corner[e] = static_cast<int8_t>(c);
      t->edge_axis[e] = static_cast<int8_t>(axis);
      topo->edge_of[c][c | (1 << axis)] = topo->edge_of[c | (1 << axis)][c] = e;
    }
  }
}

// Faces: axis k, side s; (a, b) = the other axes in cyclic order, so e_a x e_b = e_k.
void BuildFaces(CubeTopology* topo) {
  int edge_face_count[12] = {0};
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    for (int s = 0; s < 2; ++s) {
      static const int ccw_plus[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};   // seen from +e_k
      static const int ccw_minus[4][2] = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};  // seen from -e_k
      FaceDef f;
      for (int i = 0; i < 4; ++i) {
        const int* ab = s ? ccw_plus[i] : ccw_minus[i];
        f.corners[i] = (s << k) | (ab[0] << a) | (ab[1] << b);
      }
      const int fi = static_cast<int>(topo->faces.size());
      topo->faces.push_back(f);
      for (int i = 0; i < 4; ++i) {
        const int e = topo->edge_of[f.corners[i]][f.corners[(i + 1) % 4]];
        topo->edge_faces[e][edge_face_count[e]++] = fi;
      }
    }
  }
  for (int e = 0; e < 12; ++e) RECON_CHECK(edge_face_count[e] == 2);
}

// The oriented segments of case `mask` on every face: next[e] is the edge a segment starting at
// a (+ to -) crossing on edge e ends on, -1 where no segment starts.
void FaceSegments(const CubeTopology& topo, int mask, int next[12]) {
  for (int i = 0; i < 12; ++i) next[i] = -1;
  for (const FaceDef& f : topo.faces) {
    struct Crossing {
      int edge;
      bool pos_to_neg;
    };
    std::vector<Crossing> x;
    for (int i = 0; i < 4; ++i) {
      const int c0 = f.corners[i], c1 = f.corners[(i + 1) % 4];
      const bool n0 = mask & (1 << c0), n1 = mask & (1 << c1);
      if (n0 != n1) x.push_back({topo.edge_of[c0][c1], !n0 && n1});
    }
    RECON_CHECK(x.size() == 0 || x.size() == 2 || x.size() == 4);
    const int m = static_cast<int>(x.size());
    for (int i = 0; i < m; ++i) {
      if (!x[i].pos_to_neg) continue;
      // Two crossings: the other one. Four: cut off the positive corner that the walk left at
      // x[i], i.e. join x[i] with the (- to +) crossing just before it.
      const Crossing& end = (m == 2) ? x[(i + 1) % 2] : x[(i + m - 1) % m];
      RECON_CHECK(!end.pos_to_neg);
      RECON_CHECK(next[x[i].edge] == -1);
      next[x[i].edge] = end.edge;
    }
  }
}

// Fans polygon p of mc into triangles: from an apex whose diagonals stay off the cube faces
// (header), else around kCentroid.
void TriangulatePolygon(const CubeTopology& topo, int p, McCase* mc) {
  const int size = mc->polygon_size[p];
  const auto& pe = mc->polygon_edges[p];
  auto add = [&](int v0, int v1, int v2) {
    RECON_CHECK(mc->num_triangles < 12);
    mc->triangle_polygon[mc->num_triangles] = static_cast<int8_t>(p);
    mc->triangles[mc->num_triangles++] = {static_cast<int8_t>(v0), static_cast<int8_t>(v1), static_cast<int8_t>(v2)};
  };
  int apex = -1;
  for (int a = 0; a < size && apex < 0; ++a) {
    bool safe = true;
    for (int j = 2; j <= size - 2 && safe; ++j)
      if (topo.ShareFace(pe[a], pe[(a + j) % size])) safe = false;
    if (safe) apex = a;
  }
  if (apex >= 0) {
    for (int j = 1; j + 1 < size; ++j) add(pe[apex], pe[(apex + j) % size], pe[(apex + j + 1) % size]);
  } else {
    for (int j = 0; j < size; ++j) add(kCentroid, pe[j], pe[(j + 1) % size]);
  }
}

// Chains the face segments of one case into closed polygons and triangulates each.
void BuildCase(const CubeTopology& topo, int mask, McCase* mc) {
  int next[12];
  FaceSegments(topo, mask, next);
  bool used[12] = {false};
  for (int start = 0; start < 12; ++start) {
    if (next[start] < 0 || used[start]) continue;
    RECON_CHECK(mc->num_polygons < 4);
    const int p = mc->num_polygons++;
    int size = 0;
    for (int e = start; !used[e]; e = next[e]) {
      RECON_CHECK(next[e] >= 0);
      used[e] = true;
      mc->polygon_edges[p][size++] = static_cast<int8_t>(e);
    }
    RECON_CHECK(size >= 3);
    mc->polygon_size[p] = static_cast<int8_t>(size);
    TriangulatePolygon(topo, p, mc);
  }
  for (int e = 0; e < 12; ++e) RECON_CHECK((next[e] >= 0) == used[e]);
}

McTable Build() {
  McTable t;
  CubeTopology topo;
  BuildEdges(&t, &topo);
  BuildFaces(&topo);
  for (int mask = 0; mask < 256; ++mask) BuildCase(topo, mask, &t.cases[mask]);
  return t;
}

}  // namespace

const McTable& MarchingCubesTable() {
  static const McTable table = Build();
  return table;
}

}  // namespace fusion_internal
}  // namespace recon
