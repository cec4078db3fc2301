// Internal helpers shared by the optim .cc files: linear-solver names and sparse-library choice.
// Ceres-free on purpose (only optim .cc files include Ceres); enum values travel as int and are
// cast back to ceres::LinearSolverType / ceres::SparseLinearAlgebraLibraryType by the callers.
// Thread safe (pure functions).
#pragma once

#include <string>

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

}  // namespace optim_internal
}  // namespace recon
