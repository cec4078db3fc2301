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

// The Ceres controls PoseGraphOptions and BundleAdjustmentOptions share, in their YAML order.
template <class V, class O>
void VisitCeresControls(V& v, O& o, const char* iterations_help, const Choices<ceres::LinearSolverType>& solvers) {
  v("max_iterations", o.max_iterations, "", iterations_help, Min(1));
  v("num_threads", o.num_threads, "", "Ceres threads (only with allow_thread_nondeterminism)", Min(1));
  v("allow_thread_nondeterminism", o.allow_thread_nondeterminism, "", "let Ceres use num_threads (not bit-stable)");
  v("linear_solver", o.linear_solver, "", "Ceres linear solver", solvers);
  v("function_tolerance", o.function_tolerance, "", "Ceres relative cost-change tolerance", Positive());
  v("gradient_tolerance", o.gradient_tolerance, "", "Ceres gradient tolerance", Positive());
  v("parameter_tolerance", o.parameter_tolerance, "", "Ceres relative step tolerance", Positive());
}

// Throws ConfigError(message, key) unless t is one of allowed and the sparse linear algebra it
// needs is compiled into this Ceres.
void CheckLinearSolver(ceres::LinearSolverType t, const Choices<ceres::LinearSolverType>& allowed,
                       const std::string& key);

}  // namespace recon
