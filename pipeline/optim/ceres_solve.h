// Internal to the optim .cc files: the Ceres solver options the pose graph and bundle adjustment
// share. Levenberg-Marquardt with the options' linear solver, iteration limit and tolerances, the
// sparse library this Ceres build has (solver_util.h), silent. Ceres sums per-thread partial
// results in scheduling order, so with more than one thread the last bits change between runs:
// one thread unless allow_thread_nondeterminism.
#pragma once

#include <ceres/solver.h>

#include "pipeline/optim/solver_util.h"

namespace recon {
namespace optim_internal {

// O: PoseGraphOptions or BundleAdjustmentOptions.
template <class O> ceres::Solver::Options LevenbergMarquardtOptions(const O& o) {
  ceres::Solver::Options so;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.linear_solver_type = o.linear_solver;
  so.sparse_linear_algebra_library_type = static_cast<ceres::SparseLinearAlgebraLibraryType>(SparseLibraryId());
  so.max_num_iterations = o.max_iterations;
  so.num_threads = o.allow_thread_nondeterminism ? o.num_threads : 1;
  so.function_tolerance = o.function_tolerance;
  so.gradient_tolerance = o.gradient_tolerance;
  so.parameter_tolerance = o.parameter_tolerance;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  return so;
}

}  // namespace optim_internal
}  // namespace recon
