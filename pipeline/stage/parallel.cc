#include "pipeline/stage/parallel.h"

#include <algorithm>
#include <exception>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/stage/interrupt.h"

namespace recon {

void ParallelForEach(int n, const std::function<void(int)>& body, const std::string& error_path) {
  std::vector<std::exception_ptr> errors(static_cast<size_t>(std::max(n, 0)));
  const StageMemoryBudget budget = CurrentStageMemoryBudget();  // the stage's, on every worker too
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < n; ++i) {
    if (StopRequested()) continue;  // SIGINT/SIGTERM: no new item (interrupt.h)
    const ScopedStageMemoryBudget scoped(budget);
    try {
      body(i);
    } catch (...) {
      errors[i] = std::current_exception();
    }
  }
  ThrowIfStopRequested();
  for (const std::exception_ptr& e : errors) {
    if (!e) continue;
    try {
      std::rethrow_exception(e);
    } catch (const ReconError&) {
      throw;
    } catch (const std::exception& other) {
      throw InputError(error_path, other.what());
    }
  }
}

}  // namespace recon
