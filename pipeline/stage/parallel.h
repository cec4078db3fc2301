// The per-item loop of every stage (DESIGN.md convention 5): OpenMP over independent frames or
// pairs, each item writing its own slot, so the output is the same for any thread count.
#pragma once

#include <functional>
#include <string>

namespace recon {

// body(i) for every i in [0, n) on the OpenMP threads (dynamic schedule, one item at a time), so
// body must write its result to item i's own slot. An exception thrown by an item does not stop
// the others; after the loop the first one in item order is rethrown: a ReconError as it was
// thrown (an OutputError stays a failed write, an InputError keeps its file), anything else as
// InputError(error_path, its message). After SIGINT/SIGTERM no new item starts and the loop
// throws Interrupted (interrupt.h) once the items in flight are done.
void ParallelForEach(int n, const std::function<void(int)>& body, const std::string& error_path);

}  // namespace recon
