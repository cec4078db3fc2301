// ParallelForEach: every item runs whatever fails, and the first failure in item order comes out
// with its type (a failed write stays exit 1, a bad input keeps its file).
#include <gtest/gtest.h>

#include <atomic>
#include <omp.h>
#include <stdexcept>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/stage/parallel.h"

namespace recon {
namespace {

TEST(ParallelForEach, RunsEveryItemIntoItsSlot) {
  omp_set_num_threads(2);
  std::vector<int> out(101, -1);
  ParallelForEach(
      101, [&](int i) { out[i] = i * i; }, "loop");
  for (int i = 0; i < 101; ++i) EXPECT_EQ(out[i], i * i);
}

// The stage's own memory budget reaches every worker (it is installed per thread by RunStage).
TEST(ParallelForEach, EveryItemSeesTheStagesMemoryBudget) {
  omp_set_num_threads(2);
  std::vector<uint64_t> seen(64, 0);
  {
    const ScopedStageMemoryBudget stage({3 << 20, "stages.cache_features.memory_budget_mb"});
    ParallelForEach(
        64, [&](int i) { seen[i] = MemoryBudgetBytes(); }, "loop");
  }
  for (int i = 0; i < 64; ++i) EXPECT_EQ(seen[i], 3u << 20) << i;
  ParallelForEach(
      64, [&](int i) { seen[i] = CurrentStageMemoryBudget().bytes; }, "loop");
  for (int i = 0; i < 64; ++i) EXPECT_EQ(seen[i], 0u) << "removed from the workers too: " << i;
}

TEST(ParallelForEach, FirstFailureInItemOrderKeepsItsType) {
  omp_set_num_threads(2);
  std::atomic<int> ran{0};
  try {
    ParallelForEach(
        50,
        [&](int i) {
          ++ran;
          if (i == 40) throw InputError("frame_40.png", "corrupt");
          if (i == 7) throw OutputError("out/7.feat", "write failed: No space left on device");
        },
        "session/20_features");
    FAIL() << "no exception";
  } catch (const OutputError& e) {
    EXPECT_EQ(e.path(), "out/7.feat");
    EXPECT_EQ(e.exit_code(), kExitStageFailed);
  }
  EXPECT_EQ(ran.load(), 50);
}

TEST(ParallelForEach, OtherExceptionsBecomeInputErrorsNamingTheLoop) {
  omp_set_num_threads(2);
  try {
    ParallelForEach(
        3,
        [](int i) {
          if (i == 1) throw std::runtime_error("bad pixel");
        },
        "session/10_frames");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "session/10_frames");
    EXPECT_EQ(e.reason(), "bad pixel");
    EXPECT_EQ(e.exit_code(), kExitBadInput);
  }
}

}  // namespace
}  // namespace recon
