// The memory budget of a run (job.memory_budget_mb): the stages estimate their large allocations
// (decoded images, laser clouds, the voxel map and TSDF, bundle adjustment) from what they know
// before allocating, and RequireMemory refuses an estimate above the budget with an error naming
// the structure, the estimate, the budget and the key to raise, instead of meeting the OOM killer
// halfway through. RunStage adds the stage's name (pipeline/stage/stage.cc); the failed stage
// leaves no manifest and the stages before it keep theirs.
//
// What is checked is one structure at a time (the largest a stage holds), not a running sum of
// the process's heap: the estimates are upper bounds of that structure alone, in bytes.
// The budget is process-wide (set by the driver from the job before the stages run); sessions
// run side by side share it, each getting budget / sessions at once. Thread safe.
// Default: job.memory_budget_mb 0 = kDefaultBudgetPercent of the machine's memory, which is the
// smaller of MemTotal (/proc/meminfo) and the cgroup limit (/sys/fs/cgroup/memory.max).
// A stage may have its own budget (stages.<stage>.memory_budget_mb): RunStage installs it on the
// thread running the stage (ScopedStageMemoryBudget) and ParallelForEach hands it to its workers,
// so side-by-side sessions in different stages each see their own. With one session at a time the
// stage budget is also the process's while the stage runs, so threads of its own (prefetch) see it.
// Memory a cache holds (the depth cache, io/depth_cache.h) counts against the budget too: a probe
// registered by the cache adds its live bytes to every estimate.
#pragma once

#include <cstdint>
#include <string>

#include "pipeline/core/error.h"

namespace recon {

constexpr int kDefaultBudgetPercent = 75;  // of PhysicalMemoryBytes(), when job.memory_budget_mb is 0
constexpr const char* kMemoryBudgetKey = "job.memory_budget_mb";

// An estimate above the budget. Exits 1 (the input and the job were fine; the machine, or the
// budget, is too small): raise job.memory_budget_mb (--memory-budget-mb N) or shrink the work.
class MemoryBudgetError : public ReconError {
 public:
  explicit MemoryBudgetError(const std::string& message) : ReconError(message, kExitStageFailed) {}
};

// Bytes of memory of this machine or container: min(MemTotal, cgroup v2 memory.max); 0 if unknown.
uint64_t PhysicalMemoryBytes();
// job.memory_budget_mb -> bytes: mb > 0 as given, 0 = kDefaultBudgetPercent of PhysicalMemoryBytes()
// (no limit when that is unknown).
uint64_t MemoryBudgetFromMb(int64_t mb);
// The process budget (job.memory_budget_mb); bytes 0 = the default (what MemoryBudgetFromMb(0) gives).
void SetMemoryBudget(uint64_t bytes);
// Sessions run side by side (>= 1): a stage's own budget is divided by it, as the job's is.
void SetMemoryBudgetShares(int sessions_at_once);
int MemoryBudgetShares();
// What RequireMemory checks against on this thread: the running stage's budget, else the process's.
uint64_t MemoryBudgetBytes();

// A stage's own budget (bytes, 0 = none: the process budget applies) and the key that sets it.
struct StageMemoryBudget {
  uint64_t bytes = 0;
  std::string key;  // "stages.fuse_map.memory_budget_mb"
};
// The stage budget installed on this thread (bytes 0 when none).
StageMemoryBudget CurrentStageMemoryBudget();
// Installs `budget` on this thread for the scope's lifetime (restores the previous one after);
// process_wide: on every thread without one of its own (only when no other stage runs meanwhile).
class ScopedStageMemoryBudget {
 public:
  explicit ScopedStageMemoryBudget(StageMemoryBudget budget, bool process_wide = false);
  ~ScopedStageMemoryBudget();
  ScopedStageMemoryBudget(const ScopedStageMemoryBudget&) = delete;
  ScopedStageMemoryBudget& operator=(const ScopedStageMemoryBudget&) = delete;

 private:
  StageMemoryBudget saved_;
  bool process_wide_;
  StageMemoryBudget saved_process_;
};

// Memory held outside the estimated structures (bytes now), added to every estimate; `what` names
// it in the error and the key that bounds it ("the depth cache (job.depth_cache_mb)"). One probe;
// nullptr removes it.
void SetHeldMemoryProbe(uint64_t (*probe)(), const char* what);

// Throws MemoryBudgetError when estimate_bytes > MemoryBudgetBytes(); `what` names the structure
// and how it was estimated ("voxel map after the next frame (held + largest growth of one frame)").
void RequireMemory(uint64_t estimate_bytes, const std::string& what);

// The largest estimate RequireMemory was given since the last reset, and its `what` (RunStage
// resets it before a stage and logs it after; process-wide, so with sessions side by side it is
// the largest of any of them).
struct MemoryEstimate {
  uint64_t bytes = 0;
  std::string what;
};
MemoryEstimate LargestMemoryEstimate();
void ResetLargestMemoryEstimate();

// "12.3 MB" (MiB, one decimal) for messages.
std::string FormatMegabytes(uint64_t bytes);

}  // namespace recon
