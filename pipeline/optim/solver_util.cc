#include "pipeline/optim/solver_util.h"

#include <ceres/types.h>

#include <map>

#include "pipeline/core/error.h"

namespace recon {
namespace optim_internal {
namespace {

const std::map<std::string, ceres::LinearSolverType>& Names() {
  static const std::map<std::string, ceres::LinearSolverType> names = {
      {"sparse_normal_cholesky", ceres::SPARSE_NORMAL_CHOLESKY},
      {"dense_normal_cholesky", ceres::DENSE_NORMAL_CHOLESKY},
      {"dense_qr", ceres::DENSE_QR},
      {"cgnr", ceres::CGNR},
      {"sparse_schur", ceres::SPARSE_SCHUR},
      {"dense_schur", ceres::DENSE_SCHUR},
      {"iterative_schur", ceres::ITERATIVE_SCHUR},
  };
  return names;
}

ceres::SparseLinearAlgebraLibraryType Library() {
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) return ceres::SUITE_SPARSE;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) return ceres::EIGEN_SPARSE;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::CX_SPARSE)) return ceres::CX_SPARSE;
  return ceres::NO_SPARSE;
}

}  // namespace

void CheckLinearSolverName(const std::string& name, bool allow_schur, const std::string& key) {
  const auto it = Names().find(name);
  const bool ok = it != Names().end() && (allow_schur ? (ceres::IsSchurType(it->second) ||
                                                         it->second == ceres::SPARSE_NORMAL_CHOLESKY)
                                                      : !ceres::IsSchurType(it->second));
  if (!ok) {
    const std::string allowed = allow_schur ? "sparse_schur, dense_schur, iterative_schur, sparse_normal_cholesky"
                                            : "sparse_normal_cholesky, dense_normal_cholesky, dense_qr, cgnr";
    throw ConfigError("must be one of " + allowed + "; got '" + name + "'", key);
  }
  const bool needs_sparse = it->second == ceres::SPARSE_NORMAL_CHOLESKY || it->second == ceres::SPARSE_SCHUR;
  if (needs_sparse && Library() == ceres::NO_SPARSE)
    throw ConfigError("'" + name + "' needs sparse linear algebra, which this Ceres build lacks", key);
}

int LinearSolverTypeId(const std::string& name) {
  const auto it = Names().find(name);
  RECON_CHECK(it != Names().end());
  return static_cast<int>(it->second);
}

int SparseLibraryId() { return static_cast<int>(Library()); }

std::string SparseLibraryName() {
  switch (Library()) {
    case ceres::SUITE_SPARSE: return "suite_sparse";
    case ceres::EIGEN_SPARSE: return "eigen_sparse";
    case ceres::CX_SPARSE: return "cx_sparse";
    default: return "none";
  }
}

}  // namespace optim_internal
}  // namespace recon
