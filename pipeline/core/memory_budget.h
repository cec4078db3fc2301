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
// The budget RequireMemory checks against; bytes 0 = the default (what MemoryBudgetFromMb(0) gives).
void SetMemoryBudget(uint64_t bytes);
uint64_t MemoryBudgetBytes();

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
