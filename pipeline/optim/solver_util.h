// Internal helpers shared by the optim .cc files: linear-solver names, sparse-library choice,
// union-find for connected components.
// Ceres-free on purpose (only optim .cc files include Ceres); enum values travel as int and are
// cast back to ceres::LinearSolverType / ceres::SparseLinearAlgebraLibraryType by the callers.
// Thread safe (pure functions).
#pragma once

#include <cstddef>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

namespace recon {
namespace optim_internal {

// Throws ConfigError(message, key) unless name is one of
//   "sparse_normal_cholesky", "dense_normal_cholesky", "dense_qr", "cgnr"            (allow_schur false)
//   "sparse_schur", "dense_schur", "iterative_schur", "sparse_normal_cholesky"      (allow_schur true)
// and the linear algebra it needs is compiled into this Ceres.
void CheckLinearSolverName(const std::string& name, bool allow_schur, const std::string& key);
// ceres::LinearSolverType of a name accepted above, as int.
int LinearSolverTypeId(const std::string& name);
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
