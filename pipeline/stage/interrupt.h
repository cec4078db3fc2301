// SIGINT / SIGTERM stop a run at an item boundary: the handler only raises a flag; the per-item
// loop (ParallelForEach) starts no new item once it is up, lets the items in flight finish (their
// writes are atomic), and throws Interrupted; the runner then removes the stage's temporary files
// and the process exits 128 + the signal (130 for SIGINT, 143 for SIGTERM). A second signal of
// the same kind kills at once (the handler is reset after the first).
#pragma once

#include <string>

#include "pipeline/core/error.h"

namespace recon {

class Interrupted : public ReconError {
 public:
  explicit Interrupted(int signal_number);
  int signal_number() const { return signal_; }

 private:
  int signal_;
};

// Installs the handlers (idempotent).
void InstallStopSignalHandlers();
// The signal that asked to stop, 0 when none.
int StopRequested();
// Throws Interrupted when a stop was requested.
void ThrowIfStopRequested();

}  // namespace recon
