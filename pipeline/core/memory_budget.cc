#include "pipeline/core/memory_budget.h"

#include <atomic>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <utility>

namespace recon {
namespace {

std::atomic<uint64_t> g_budget{0};  // 0 = not set: the default
std::atomic<int> g_shares{1};
thread_local StageMemoryBudget t_stage_budget;  // bytes 0: none
std::mutex g_stage_mutex;
StageMemoryBudget g_stage_budget;  // the process-wide stage budget (bytes 0: none)
std::atomic<uint64_t (*)()> g_held_probe{nullptr};
std::atomic<const char*> g_held_what{""};
std::mutex g_largest_mutex;
MemoryEstimate g_largest;

uint64_t MemTotalBytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  uint64_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemTotal:") return kb * 1024;
  return 0;
}

// cgroup v2 limit of this process's group ("max" or absent = none).
uint64_t CgroupLimitBytes() {
  std::ifstream in("/sys/fs/cgroup/memory.max");
  std::string v;
  if (!(in >> v) || v == "max") return 0;
  try {
    return std::stoull(v);
  } catch (const std::exception&) {
    return 0;
  }
}

}  // namespace

uint64_t PhysicalMemoryBytes() {
  static const uint64_t bytes = [] {
    const uint64_t total = MemTotalBytes(), cgroup = CgroupLimitBytes();
    if (total == 0) return cgroup;
    return cgroup > 0 && cgroup < total ? cgroup : total;
  }();
  return bytes;
}

uint64_t MemoryBudgetFromMb(int64_t mb) {
  if (mb > 0) return static_cast<uint64_t>(mb) << 20;
  const uint64_t physical = PhysicalMemoryBytes();
  return physical == 0 ? UINT64_MAX : physical / 100 * kDefaultBudgetPercent;
}

void SetMemoryBudget(uint64_t bytes) { g_budget.store(bytes, std::memory_order_relaxed); }

void SetMemoryBudgetShares(int sessions_at_once) {
  g_shares.store(sessions_at_once > 1 ? sessions_at_once : 1, std::memory_order_relaxed);
}

int MemoryBudgetShares() { return g_shares.load(std::memory_order_relaxed); }

StageMemoryBudget CurrentStageMemoryBudget() {
  if (t_stage_budget.bytes > 0) return t_stage_budget;
  const std::lock_guard<std::mutex> l(g_stage_mutex);
  return g_stage_budget;
}

uint64_t MemoryBudgetBytes() {
  if (const StageMemoryBudget s = CurrentStageMemoryBudget(); s.bytes > 0) return s.bytes;
  const uint64_t b = g_budget.load(std::memory_order_relaxed);
  return b > 0 ? b : MemoryBudgetFromMb(0);
}

ScopedStageMemoryBudget::ScopedStageMemoryBudget(StageMemoryBudget budget, bool process_wide)
    : saved_(std::move(t_stage_budget)), process_wide_(process_wide) {
  if (process_wide_) {
    const std::lock_guard<std::mutex> l(g_stage_mutex);
    saved_process_ = g_stage_budget;
    g_stage_budget = budget;
  }
  t_stage_budget = std::move(budget);
}

ScopedStageMemoryBudget::~ScopedStageMemoryBudget() {
  t_stage_budget = std::move(saved_);
  if (process_wide_) {
    const std::lock_guard<std::mutex> l(g_stage_mutex);
    g_stage_budget = std::move(saved_process_);
  }
}

void SetHeldMemoryProbe(uint64_t (*probe)(), const char* what) {
  g_held_what.store(what ? what : "", std::memory_order_relaxed);
  g_held_probe.store(probe, std::memory_order_release);
}

std::string FormatMegabytes(uint64_t bytes) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f MB", static_cast<double>(bytes) / (1 << 20));
  return buf;
}

MemoryEstimate LargestMemoryEstimate() {
  const std::lock_guard<std::mutex> l(g_largest_mutex);
  return g_largest;
}

void ResetLargestMemoryEstimate() {
  const std::lock_guard<std::mutex> l(g_largest_mutex);
  g_largest = MemoryEstimate();
}

void RequireMemory(uint64_t estimate_bytes, const std::string& what) {
  {
    const std::lock_guard<std::mutex> l(g_largest_mutex);
    if (estimate_bytes > g_largest.bytes) g_largest = {estimate_bytes, what};
  }
  const uint64_t budget = MemoryBudgetBytes();
  uint64_t (*probe)() = g_held_probe.load(std::memory_order_acquire);
  const uint64_t held = probe ? probe() : 0;
  if (estimate_bytes <= budget && held <= budget - estimate_bytes) return;
  const StageMemoryBudget stage = CurrentStageMemoryBudget();
  const std::string raise = stage.bytes > 0 ? stage.key + "; raise it with --set " + stage.key
                                            : std::string(kMemoryBudgetKey) +
                                                  "; raise it with --memory-budget-mb N or --set " + kMemoryBudgetKey;
  const std::string held_text =
      held > 0 ? " with " + FormatMegabytes(held) + " held by " + g_held_what.load(std::memory_order_relaxed) : "";
  throw MemoryBudgetError("memory budget exceeded: " + what + " needs an estimated " + FormatMegabytes(estimate_bytes) +
                          held_text + ", the budget is " + FormatMegabytes(budget) + " (" + raise + "=N, in MB)");
}

}  // namespace recon
