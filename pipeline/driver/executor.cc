#include "pipeline/driver/executor.h"

#include "pipeline/core/error.h"
#include "pipeline/driver/slurm_executor.h"

namespace recon {

bool SubmittedTask::Active() const {
  return state == "PENDING" || state == "RUNNING" || state == "CONFIGURING" || state == "COMPLETING" ||
         state == "REQUEUED" || state == "RESIZING" || state == "SUSPENDED";
}

int LocalExecutor::Run(const JobSpec& job, const RunOptions& o, StageId from, StageId to) {
  return RunStages(job, o, from, to);
}

const std::vector<std::string>& ExecutorNames() {
  static const std::vector<std::string> names = {"local", "slurm"};
  return names;
}

std::unique_ptr<Executor> MakeExecutor(const std::string& name, const ExecutorSettings& settings) {
  if (name == "local") return std::make_unique<LocalExecutor>();
  if (name == "slurm") return std::make_unique<SlurmExecutor>(settings);
  throw ConfigError("unknown executor '" + name + "' (local or slurm)", "--executor");
}

}  // namespace recon
