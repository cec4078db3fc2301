// Executors: where the stages of a job run. `local` runs them in this process, in order
// (RunStages); `slurm` submits one job array per stage to a Slurm cluster (slurm_executor.h).
// Another engine is one more class behind this interface and one more name in MakeExecutor.
// Every executor runs only the stages that are not up to date, so running a job again after a
// failure runs the missing and failed part only.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/driver/job_runner.h"

namespace recon {

// Command-line settings of an executor (`recon run --executor NAME ...`). The Slurm fields left
// empty (0) take job.slurm's value.
struct ExecutorSettings {
  SlurmOptions slurm;
  bool wait = false;                   // block until every submitted task has ended (cluster executors)
  std::vector<std::string> overrides;  // the job's --set key=value, for executors that start new processes
};

// One stage of one session as an engine knows it: what was submitted and how it ended.
struct SubmittedTask {
  std::string session;
  StageId stage = StageId::kExtractFrames;
  std::string job_id;     // engine id, e.g. "1234_0" (Slurm array job 1234, task 0)
  std::string state;      // engine state: PENDING, RUNNING, COMPLETED, FAILED, CANCELLED, ... or UNKNOWN
  std::string exit_code;  // "1:0" (Slurm: code:signal) or "" while it runs
  std::string log;        // path of the task's log
  bool Active() const;    // still queued or running
};

class Executor {
 public:
  virtual ~Executor() = default;
  virtual std::string name() const = 0;
  // Runs (or submits) the stages [from, to] of the selected sessions that are not up to date.
  // Returns the exit code: kExitOk, or kExitStageFailed when a stage failed (for a submission
  // without --wait: when submitting failed).
  virtual int Run(const JobSpec& job, const RunOptions& o, StageId from, StageId to) = 0;
  // The latest submission of each (session, stage) with its current state; empty for `local`.
  virtual std::vector<SubmittedTask> Submitted(const JobSpec& job) const = 0;
  // Cancels what this executor submitted for the job and is still queued or running; returns
  // the number of engine jobs cancelled.
  virtual int Cancel(const JobSpec& job) const = 0;
};

class LocalExecutor : public Executor {
 public:
  std::string name() const override { return "local"; }
  int Run(const JobSpec& job, const RunOptions& o, StageId from, StageId to) override;
  std::vector<SubmittedTask> Submitted(const JobSpec&) const override { return {}; }
  int Cancel(const JobSpec&) const override { return 0; }
};

// "local" or "slurm"; throws ConfigError naming --executor for another name.
std::unique_ptr<Executor> MakeExecutor(const std::string& name, const ExecutorSettings& settings = {});
// Every executor name MakeExecutor accepts.
const std::vector<std::string>& ExecutorNames();

}  // namespace recon
