#include "pipeline/optim/linear_solver.h"

#include <cctype>
#include <initializer_list>

#include "pipeline/core/error.h"
#include "pipeline/optim/solver_util.h"

namespace recon {
namespace {

Choices<ceres::LinearSolverType> Named(std::initializer_list<ceres::LinearSolverType> types) {
  Choices<ceres::LinearSolverType> c({});
  for (ceres::LinearSolverType t : types) c.items.emplace_back(LinearSolverName(t), t);
  return c;
}

}  // namespace

std::string LinearSolverName(ceres::LinearSolverType t) {
  std::string s = ceres::LinearSolverTypeToString(t);
  for (char& ch : s) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return s;
}

Choices<ceres::LinearSolverType> PoseGraphLinearSolverChoices() {
  return Named({ceres::SPARSE_NORMAL_CHOLESKY, ceres::DENSE_NORMAL_CHOLESKY, ceres::DENSE_QR, ceres::CGNR});
}

Choices<ceres::LinearSolverType> BundleAdjustmentLinearSolverChoices() {
  return Named({ceres::SPARSE_SCHUR, ceres::ITERATIVE_SCHUR, ceres::DENSE_SCHUR, ceres::SPARSE_NORMAL_CHOLESKY});
}

void CheckLinearSolver(ceres::LinearSolverType t, const Choices<ceres::LinearSolverType>& allowed,
                       const std::string& key) {
  bool ok = false;
  for (const auto& item : allowed.items) ok = ok || item.second == t;
  if (!ok) throw ConfigError("must be " + allowed.AsLimits().Describe() + "; got '" + LinearSolverName(t) + "'", key);
  const bool needs_sparse = t == ceres::SPARSE_NORMAL_CHOLESKY || t == ceres::SPARSE_SCHUR;
  if (needs_sparse && optim_internal::SparseLibraryId() == static_cast<int>(ceres::NO_SPARSE))
    throw ConfigError("'" + LinearSolverName(t) + "' needs sparse linear algebra, which this Ceres build lacks", key);
}

}  // namespace recon
