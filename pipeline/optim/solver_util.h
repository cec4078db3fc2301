// Internal helpers shared by the optim .cc files: sparse-library choice, union-find for connected
// components. Ceres-free (the library type travels as int, cast back to
// ceres::SparseLinearAlgebraLibraryType by the callers); linear solvers: linear_solver.h.
// Thread safe (pure functions).
#pragma once

#include <cstddef>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

namespace recon {
namespace optim_internal {

// ceres::SparseLinearAlgebraLibraryType to use: SUITE_SPARSE if available, else EIGEN_SPARSE,
// else CX_SPARSE, else NO_SPARSE; as int.
int SparseLibraryId();
// Name of SparseLibraryId() ("suite_sparse", "eigen_sparse", "cx_sparse", "none").
std::string SparseLibraryName();

// Disjoint sets over 0..n-1 with path halving; the smaller index is always the root, so the
// components (and their representatives) do not depend on the order of the unions.
struct UnionFind {
  explicit UnionFind(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), size_t{0}); }
  size_t Find(size_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void Union(size_t a, size_t b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return;
    if (b < a) std::swap(a, b);
    parent[b] = a;
  }
  std::vector<size_t> parent;
};

}  // namespace optim_internal
}  // namespace recon
