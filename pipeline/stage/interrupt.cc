#include "pipeline/stage/interrupt.h"

#include <signal.h>

#include <atomic>
#include <cstring>

namespace recon {
namespace {

std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs a lock-free flag");

extern "C" void OnStopSignal(int sig) { g_stop_signal.store(sig, std::memory_order_relaxed); }

std::string SignalName(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : std::to_string(sig); }

}  // namespace

Interrupted::Interrupted(int sig)
    : ReconError("interrupted by " + SignalName(sig) +
                     ": stopped after the items in flight; the stage is incomplete and reruns next time",
                 128 + sig),
      signal_(sig) {}

void InstallStopSignalHandlers() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof(sa));
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND | SA_RESTART;  // a second signal takes the default action: ends at once
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

int StopRequested() { return g_stop_signal.load(std::memory_order_relaxed); }

void ThrowIfStopRequested() {
  if (const int sig = StopRequested()) throw Interrupted(sig);
}

}  // namespace recon
