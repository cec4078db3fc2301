// The Slurm executor (`recon run JOB.yaml --executor slurm`): one job array per stage across the
// job's sessions, array task i = the job's session i (a sessions.txt file maps one to the other),
// each task running the stage's own executable (build/bin/recon-<stage> --job ... --session ...).
// A stage's array waits for the earlier arrays of the same submission with
// --dependency=aftercorr (task i waits only for task i, so one failing session does not hold the
// others back); only the (stage, session) pairs that are not up to date are submitted.
//
// Everything it writes sits under <workspace>/slurm/ (no stage reads it):
//   submitted.tsv                      every task ever submitted: submission, stage, session, job id, log
//   <submission>/sessions.txt          line i+1 = name of array task i's session
//   <submission>/<stage>.sbatch        the batch script submitted for the stage
//   <submission>/logs/<stage>.<i>.log  stdout+stderr of array task i
// Only the workspace path needs to be shared between the nodes (and the build and the inputs).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "pipeline/driver/executor.h"

namespace recon {

// <workspace>/slurm
std::string SlurmDir(const JobSpec& job);

// One stage's job array. kWhole and kMerge: the array task ids are indices into job.sessions (the
// stage, or the merge of its parts, per session). kChunks: task i computes chunks[i], an item range
// of one session (job.slurm.items_per_task), listed in <submission>/<stage>.chunks.txt.
struct ChunkTask {
  int session = 0;  // index into job.sessions
  ItemRange items;
};
enum class ArrayKind { kWhole, kChunks, kMerge };
struct StageArray {
  StageId stage = StageId::kExtractFrames;
  std::vector<int> tasks;
  ArrayKind kind = ArrayKind::kWhole;
  std::vector<ChunkTask> chunks;  // kChunks only
};
// Splits a stage array of a stage with item ranges into chunks of items_per_task items: a session
// whose item bound is known (StageDef::item_bound, its folder item_bound_from up to date, i.e. not
// in `arrays_before` for that session) becomes ceil(bound / items_per_task) chunk tasks plus one
// merge task; the others stay whole. Returns the arrays to submit in order (whole, chunks, merge;
// those without tasks left out).
std::vector<StageArray> SplitIntoChunks(const JobSpec& job, const RunOptions& o, const StageArray& whole,
                                        const std::vector<StageArray>& arrays_before, int items_per_task);
// "<session> FIRST:LAST" per line: what chunk task i (line i+1) computes.
std::string ChunksText(const JobSpec& job, const StageArray& chunks);
// Per stage of [from, to] in table order: the selected sessions where the stage is not up to date
// (every selected session with o.force). Stages with no task are left out.
std::vector<StageArray> PlanStageArrays(const JobSpec& job, const RunOptions& o, StageId from, StageId to);

// "0,2-4" for {0, 2, 3, 4} (sbatch --array syntax); tasks sorted ascending.
std::string ArraySpec(const std::vector<int>& tasks);
// The task ids of an --array / ArrayTaskId list: "0,2-4", "0-7%2" (the %limit is ignored).
std::vector<int> ParseArraySpec(const std::string& spec);

// The command-line values over the job's (an empty string or 0 keeps the job's).
SlurmOptions MergeSlurmOptions(const SlurmOptions& cli, const SlurmOptions& job);
// sbatch --cpus-per-task: slurm.cpus_per_task, else the thread budget (--threads, job.threads),
// else 1 (0 = all cores means nothing before a node is chosen).
int CpusPerTask(const JobSpec& job, const RunOptions& o, const SlurmOptions& slurm);
// sbatch --mem, MB: slurm.mem_mb, else a per-stage base plus the depth cache budget.
int MemoryPerTaskMb(const JobSpec& job, StageId stage, const SlurmOptions& slurm);

// What a batch script needs besides the job and the array.
struct SbatchInputs {
  std::string job_file;        // absolute path of the job file
  std::string bin_dir;         // folder of the recon-<stage> executables
  std::string submission_dir;  // <workspace>/slurm/<submission>
  SlurmOptions slurm;          // merged options
  int cpus_per_task = 1;
  int mem_mb = 1024;
  std::vector<std::string> dependencies;  // job ids of the earlier arrays of this submission (aftercorr)
  std::vector<std::string> after_all;     // job ids whose every task must have ended (afterany)
  std::vector<std::string> overrides;     // --set key=value, passed on to every task
  bool force = false;
};
// The sbatch script of one stage's array (deterministic text; tests keep golden copies).
std::string SbatchScript(const JobSpec& job, const StageArray& array, const SbatchInputs& in);
// Log path of array task `task` of the stage (what --output expands to).
std::string TaskLogPath(const std::string& submission_dir, StageId stage, int task);
std::string TaskLogPath(const std::string& submission_dir, const StageArray& array, int task);
// <stage>, <stage>.chunks or <stage>.merge: the name of the array's script, log and job.
std::string ArrayName(const StageArray& array);

// "" when the workspace can be reached from the nodes; otherwise why not. A workspace on a
// node-local filesystem (tmpfs, or under /tmp, /var/tmp, /dev/shm, /run) is refused unless every
// node of the partition is this host (a one-node cluster).
std::string WorkspaceNotSharedReason(const std::string& workspace, bool on_tmpfs, const std::vector<std::string>& nodes,
                                     const std::vector<std::string>& this_host_names);

// MaxArraySize from `scontrol show config` ("MaxArraySize = 1001"); 0 when absent. Array task ids
// must be below it, and ours are the sessions' positions in the job.
int ParseMaxArraySize(const std::string& scontrol_config);

// Task states from `scontrol -o show job ID` lines (ArrayJobId, ArrayTaskId, JobState, ExitCode)
// or `sacct -n -P -X -o JobID,State,ExitCode` lines ("123_4|FAILED|1:0"); key "<array job>_<task>".
struct TaskState {
  std::string state, exit_code;
};
std::map<std::string, TaskState> ParseScontrolJobs(const std::string& text);
std::map<std::string, TaskState> ParseSacct(const std::string& text);

class SlurmExecutor : public Executor {
 public:
  explicit SlurmExecutor(ExecutorSettings settings) : settings_(std::move(settings)) {}
  std::string name() const override { return "slurm"; }
  // Submits and prints the job ids at once; with settings.wait, waits and prints each task's end.
  int Run(const JobSpec& job, const RunOptions& o, StageId from, StageId to) override;
  std::vector<SubmittedTask> Submitted(const JobSpec& job) const override;
  int Cancel(const JobSpec& job) const override;

 private:
  ExecutorSettings settings_;
};

}  // namespace recon
