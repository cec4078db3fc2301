// The job runner: a checked job, its resolved form per session, and the stages run in order for
// each selected session (`recon run`, the stage executables) or listed with their state
// (`recon status`). Results go to stdout, one line per stage and session; progress to stderr.
#pragma once

#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/stage/stage.h"

namespace recon {

// LoadJob plus binding every stage's options and every synthetic session's options, so a job is
// checked whole before anything runs. Throws ConfigError.
JobSpec LoadCheckedJob(const std::string& path, const std::vector<std::string>& overrides);
// <workspace>/<session>/job.resolved.yaml: every key with defaults filled in (atomic write).
std::string ResolvedJobYaml(const JobSpec& job, const SessionSpec& session);
void WriteResolvedJob(const JobSpec& job, const SessionSpec& session);
// threads option -> OpenMP thread count (0 = all cores).
int ResolveThreads(int requested);

struct RunOptions {
  std::vector<std::string> sessions;  // names or globs ('tum_*', fnmatch); empty: all of the job's
  bool force = false;
  bool quiet = false;
  int threads = -1;           // -1: job.threads
  int sessions_at_once = -1;  // -1: job.sessions_at_once
  bool wait_lock = false;     // another run holds the session's lock: wait for it (default: fail at once)
  // One stage only (stage.h, item ranges): compute just these items into a part, or merge the parts.
  ItemRange items;
  bool merge = false;
  bool Chunked() const { return merge || !items.All(); }
};

// The job's sessions of those names or globs, in job order (all when empty); throws ConfigError for
// a name or glob that matches none, listing the job's sessions.
std::vector<const SessionSpec*> SelectSessions(const JobSpec& job, const std::vector<std::string>& names);
StageContext MakeStageContext(const JobSpec& job, const SessionSpec& session, StageId stage, const RunOptions& o);

// The thread budget split over sessions run side by side: `at_once` sessions run together, the
// i-th of them with threads[i] OpenMP threads (together the budget; each at least 1).
struct SessionSchedule {
  int at_once = 1;
  std::vector<int> threads;
};
// sessions_at_once 0 (auto): min(sessions, budget) at once, so a budget of T threads runs T small
// sessions with one thread each instead of one after another with idle cores. Every stage gives
// byte-identical outputs with any thread count, so the split changes no artifact.
SessionSchedule ScheduleSessions(int sessions, int thread_budget, int sessions_at_once);

// Runs the stages [from, to] of the table for each selected session, skipping those up to date,
// sessions side by side as ScheduleSessions says. A failed stage ends its session; a session that
// fails (a stage, its input, its lock) does not stop the others, and every session's outcome is
// listed at the end ("job: ..." lines). Returns kExitOk, or the exit code of the first failed
// session in job order (kExitStageFailed for a failed stage, kExitBadInput for a missing folder,
// ...). Interrupted (SIGINT/SIGTERM) is rethrown once every session has stopped.
int RunStages(const JobSpec& job, const RunOptions& o, StageId from, StageId to);

// One stage's state in one session, as `recon status` prints it.
// Why the stage does not run for this session, or "" when it does: calibrate_extrinsics runs for
// camera_lidar sessions (and for others only when the job names the stage, which the stage then
// refuses with a ConfigError); the stages after it do not read camera_lidar sessions yet.
std::string StageSkipReason(const JobSpec& job, const SessionSpec& s, StageId stage);

struct StageState {
  StageId stage;
  FreshnessReport freshness;
};
// Every stage of a session in order. A stage whose own manifest matches is still stale when one
// of the stages it reads under this job (StageDef::upstream) is not up to date, since that one
// reruns first.
std::vector<StageState> SessionStatus(const JobSpec& job, const SessionSpec& session, const RunOptions& o);

}  // namespace recon
