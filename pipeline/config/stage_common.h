// Keys every stage's section has besides the stage's own options (stages.<stage>.<key>). They are
// read by the stage framework, not by the stage: they change how a stage runs, never what it
// writes, so they stay out of the stage's options, its resolved YAML and its config hash (changing
// one does not make the stage stale). JobSpec::StageNode hands a stage its section without them.
#pragma once

#include <string>

#include "pipeline/config/job.h"
#include "pipeline/config/options.h"

namespace recon {

struct StageCommonOptions {
  int memory_budget_mb = 0;  // MB; 0 = job.memory_budget_mb (core/memory_budget.h)
};
template <class V> void Visit(V& v, StageCommonOptions& o) {
  v("memory_budget_mb", o.memory_budget_mb, "MB",
    "this stage's own memory budget, in place of job.memory_budget_mb (divided the same way between side-by-side "
    "sessions; no artifact depends on it); 0 = the job's",
    Min(0));
}

// The common keys of stage `stage` from the job; ConfigError naming stages.<stage>.<key> and its line.
StageCommonOptions StageCommonOptionsFromJob(const JobSpec& job, const std::string& stage);
// True for the keys of StageCommonOptions.
bool IsStageCommonKey(const std::string& key);

}  // namespace recon
