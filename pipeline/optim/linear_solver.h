// Ceres linear solvers as option values: our YAML spells Ceres' names in lower case
// ("sparse_schur" for ceres::SPARSE_SCHUR); the conversion uses Ceres' own
// LinearSolverTypeToString. Each solve allows its own subset (Schur types need landmarks to
// eliminate, so the pose graph allows none of them). Thread safe (pure functions).
#pragma once

#include <ceres/types.h>

#include <string>

#include "pipeline/config/options.h"

namespace recon {

// "sparse_normal_cholesky" for ceres::SPARSE_NORMAL_CHOLESKY.
std::string LinearSolverName(ceres::LinearSolverType t);

// The allowed solvers of the pose graph: sparse_normal_cholesky, dense_normal_cholesky, dense_qr, cgnr.
Choices<ceres::LinearSolverType> PoseGraphLinearSolverChoices();
// The allowed solvers of bundle adjustment: sparse_schur, iterative_schur, dense_schur, sparse_normal_cholesky.
Choices<ceres::LinearSolverType> BundleAdjustmentLinearSolverChoices();

// Throws ConfigError(message, key) unless t is one of allowed and the sparse linear algebra it
// needs is compiled into this Ceres.
void CheckLinearSolver(ceres::LinearSolverType t, const Choices<ceres::LinearSolverType>& allowed,
                       const std::string& key);

}  // namespace recon
