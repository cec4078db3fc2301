#include "pipeline/optim/solver_util.h"

#include <ceres/types.h>

#include "pipeline/core/error.h"

namespace recon {
namespace optim_internal {
namespace {

ceres::SparseLinearAlgebraLibraryType Library() {
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) return ceres::SUITE_SPARSE;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) return ceres::EIGEN_SPARSE;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::CX_SPARSE)) return ceres::CX_SPARSE;
  return ceres::NO_SPARSE;
}

}  // namespace

int SparseLibraryId() { return static_cast<int>(Library()); }

std::string SparseLibraryName() {
  switch (Library()) {
    case ceres::SUITE_SPARSE:
      return "suite_sparse";
    case ceres::EIGEN_SPARSE:
      return "eigen_sparse";
    case ceres::CX_SPARSE:
      return "cx_sparse";
    default:
      return "none";
  }
}

}  // namespace optim_internal
}  // namespace recon
