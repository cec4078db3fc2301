#include "pipeline/driver/job_runner.h"

#include <omp.h>

#include <fnmatch.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/driver/stage_list.h"
#include "pipeline/io/depth_cache.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/session_error.h"
#include "pipeline/io/workspace_lock.h"
#include "pipeline/sources/synthetic_laser.h"
#include "pipeline/stage/interrupt.h"
#include "pipeline/sources/synthetic_session.h"

namespace recon {

namespace {
// The memory budget and the depth cache's for `at_once` sessions side by side (memory_budget.h):
// the budget is split between them, and the cache (which only saves decoding, results unchanged)
// takes at most half of it so the stages' own structures keep the rest.
void SetRunBudgets(const JobSpec& job, int at_once) {
  const uint64_t budget = MemoryBudgetFromMb(job.job.memory_budget_mb) / static_cast<uint64_t>(std::max(1, at_once));
  SetMemoryBudget(budget);
  SetMemoryBudgetShares(at_once);  // a stage's own budget is split the same way
  SetDepthCacheBudget(static_cast<size_t>(std::min<uint64_t>(uint64_t(job.job.depth_cache_mb) << 20, budget / 2)));
}
}  // namespace

int ResolveThreads(int requested) { return requested > 0 ? requested : std::max(1, omp_get_num_procs()); }

JobSpec LoadCheckedJob(const std::string& path, const std::vector<std::string>& overrides) {
  JobSpec job = LoadJob(path, overrides, StageNames());
  try {
    for (const StageDef* def : AllStageDefs()) {
      YAML::Emitter e;
      def->resolve(job, &e);  // throws ConfigError on a bad section
      StageCommonOptionsFromJob(job, def->name());
    }
    for (const auto& s : job.sessions) {
      if (s.source == SourceType::kSynthetic) ResolvedSyntheticYaml(job, s);
      if (s.source == SourceType::kSyntheticLaser) ResolvedSyntheticLaserYaml(job, s);
    }
  } catch (const ConfigError& e) {
    RethrowAgainstOverride(e, overrides);
    throw;
  }
  return job;
}

std::string ResolvedJobYaml(const JobSpec& job, const SessionSpec& session) {
  YAML::Emitter e;
  e << YAML::Comment("fully resolved job for session " + session.name + " (every key, defaults filled in)");
  e << YAML::BeginMap;
  JobSpec one = job;
  one.sessions = {session};
  // reset(), not operator=: yaml-cpp nodes share storage, and assignment would rewrite the job's own node.
  if (session.source == SourceType::kSynthetic)
    one.sessions[0].synthetic.reset(YAML::Load(ResolvedSyntheticYaml(job, session)));
  EmitJobHead(&e, one);
  e << YAML::Key << "stages" << YAML::Value << YAML::BeginMap;
  for (const StageDef* def : AllStageDefs()) {
    e << YAML::Key << def->name() << YAML::Value;
    def->resolve(job, &e);
  }
  e << YAML::EndMap << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

void WriteResolvedJob(const JobSpec& job, const SessionSpec& session) {
  const std::string dir = job.SessionDir(session);
  MakeDirs(dir);
  WriteFileAtomic(JoinPath(dir, "job.resolved.yaml"), ResolvedJobYaml(job, session));
}

std::vector<const SessionSpec*> SelectSessions(const JobSpec& job, const std::vector<std::string>& names) {
  std::vector<const SessionSpec*> out;
  std::vector<bool> chosen(job.sessions.size(), false);
  for (const auto& n : names) {
    bool any = false;
    for (size_t i = 0; i < job.sessions.size(); ++i)
      if (job.sessions[i].name == n || fnmatch(n.c_str(), job.sessions[i].name.c_str(), 0) == 0) any = chosen[i] = true;
    if (!any) {
      std::string list;
      for (const auto& s : job.sessions) list += (list.empty() ? "" : ", ") + s.name;
      throw ConfigError("no session named '" + n + "' in the job (sessions: " + list + ")", "--session", job.file);
    }
  }
  for (size_t i = 0; i < job.sessions.size(); ++i)
    if (names.empty() || chosen[i]) out.push_back(&job.sessions[i]);
  return out;
}

StageContext MakeStageContext(const JobSpec& job, const SessionSpec& s, StageId stage, const RunOptions& o) {
  StageContext c;
  c.job = &job;
  c.session = &s;
  c.session_dir = job.SessionDir(s);
  c.stage_dir = c.DirOf(stage);
  c.threads = ResolveThreads(o.threads >= 0 ? o.threads : job.job.threads);
  c.force = o.force;
  c.quiet = o.quiet;
  c.items = o.items;
  return c;
}

std::string StageSkipReason(const JobSpec& job, const SessionSpec& s, StageId stage) {
  const bool rig = s.source == SourceType::kCameraLidar;
  if (stage == StageId::kCalibrateExtrinsics) {
    if (rig || s.camera.depth_registration == "estimated" || job.stages.count(Identity(stage).name)) return "";
    return "not a camera_lidar session (nor camera.depth_registration: estimated)";
  }
  return rig ? "camera_lidar session: the stages after calibrate_extrinsics do not read rig sessions yet" : "";
}

namespace {

void PrintReport(const StageReport& r) {
  std::fprintf(stdout, "%-24s %-20s %-10s %7.2f s  %s\n", r.stage.c_str(), r.session.c_str(), ToString(r.status),
               r.wall_s, r.summary.c_str());
  size_t shown = 0;
  for (const auto& f : r.failures) {
    if (++shown > 10) {
      std::fprintf(stdout, "    ... %zu more failed items (see the stage folder)\n", r.failures.size() - 10);
      break;
    }
    std::fprintf(stdout, "    item %lld: %s: %s\n", (long long)f.item, f.reason.c_str(), f.detail.c_str());
  }
  std::fflush(stdout);
}

}  // namespace

namespace {

// --items / --merge: the part of one stage, or the merge of its parts, for each selected session.
int RunStageChunk(const JobSpec& job, const RunOptions& o, StageId stage) {
  const StageDef& def = StageDefinition(stage);
  if (!def.SupportsItems())
    throw ConfigError("stage " + def.name() + " does not run item ranges (--items, --merge)",
                      o.merge ? "--merge" : "--items");
  if (o.merge && !o.items.All()) throw ConfigError("--merge excludes --items", "--merge");
  int code = kExitOk;
  for (const SessionSpec* s : SelectSessions(job, o.sessions)) {
    WriteResolvedJob(job, *s);
    SetRunBudgets(job, 1);
    const StageContext ctx = MakeStageContext(job, *s, stage, o);
    StageReport r;
    if (o.merge) {
      r = MergeStageParts(def, ctx);
    } else {
      RunStageItems(def, ctx, &r);
    }
    PrintReport(r);
    if (r.status == StageStatus::kFailed) code = kExitStageFailed;
  }
  SetDepthCacheBudget(0);
  return code;
}

}  // namespace

SessionSchedule ScheduleSessions(int sessions, int thread_budget, int sessions_at_once) {
  SessionSchedule p;
  const int budget = std::max(1, thread_budget);
  p.at_once = std::max(1, std::min(sessions, sessions_at_once > 0 ? sessions_at_once : budget));
  for (int i = 0; i < p.at_once; ++i) p.threads.push_back(std::max(1, budget / p.at_once + (i < budget % p.at_once)));
  return p;
}

namespace {

// How one session of a bulk run ended.
struct SessionOutcome {
  int code = kExitOk;
  std::string failed_stage;  // the stage that failed, or ""
  std::string error;         // the error that ended the session before or between its stages, or ""
  std::exception_ptr interrupted;
};

// The stages [from, to] of one session; errors are caught into the outcome so the others go on.
SessionOutcome RunSession(const JobSpec& job, const SessionSpec& s, const RunOptions& o, StageId from, StageId to,
                          std::mutex* out_mutex) {
  SessionOutcome out;
  std::optional<WorkspaceLock> lock;
  try {
    lock.emplace(job.SessionDir(s), o.wait_lock);             // one run per session folder
    RemoveTempFiles(job.SessionDir(s), /*recursive=*/false);  // job.resolved.yaml's; stage folders: RunStage
    WriteResolvedJob(job, s);
    for (size_t i = StageIndex(from); i <= StageIndex(to); ++i) {
      const StageDef& def = *AllStageDefs()[i];
      if (const std::string why = StageSkipReason(job, s, def.id); !why.empty()) {
        {
          const std::lock_guard<std::mutex> l(*out_mutex);
          std::fprintf(stdout, "%-24s %-20s %-10s %s\n", def.name().c_str(), s.name.c_str(), "skipped", why.c_str());
        }
        if (s.source == SourceType::kCameraLidar) break;  // nothing after calibrate_extrinsics runs for a rig
        continue;
      }
      if (!o.quiet) LogHeading(def.name() + " [" + s.name + "]");
      const StageReport r = RunStage(def, MakeStageContext(job, s, def.id, o));
      {
        const std::lock_guard<std::mutex> l(*out_mutex);
        PrintReport(r);
      }
      if (r.status == StageStatus::kFailed) {
        // extract_frames reads the raw session: its failing (unreadable, corrupt or missing frames
        // over max_failed_fraction, or none usable) is bad input; a later stage's is a stage failure.
        out.code = def.id == StageId::kExtractFrames ? kExitBadInput : kExitStageFailed;
        out.failed_stage = def.name();
        break;
      }
    }
  } catch (const Interrupted&) {
    out.interrupted = std::current_exception();
    out.code = kExitStageFailed;
  } catch (const ReconError& e) {
    out.code = e.exit_code();
    out.error = e.what();
  } catch (const std::exception& e) {
    out.code = kExitStageFailed;
    out.error = e.what();
  }
  if (!out.error.empty()) {
    const std::lock_guard<std::mutex> l(*out_mutex);
    std::fprintf(stderr, "error: session %s: %s\n", s.name.c_str(), out.error.c_str());
  }
  // Under the lock (a run held off by another's lock leaves that run's record alone): the report
  // tells a failed session from one never run by this file. Not after an interrupt (its stage
  // folder without a manifest says so).
  if (lock && !out.interrupted) {
    try {
      if (out.code == kExitOk) {
        RemoveSessionError(job.SessionDir(s));
      } else {
        WriteSessionError(job.SessionDir(s), {out.code, out.failed_stage, out.error});
      }
    } catch (const ReconError& e) {
      const std::lock_guard<std::mutex> l(*out_mutex);
      std::fprintf(stderr, "warning: session %s: %s\n", s.name.c_str(), e.what());
    }
  }
  return out;
}

// A copy of the job with its own YAML trees: yaml-cpp nodes share storage on copy, and reading a
// node is not thread-safe (lookups may add to the tree), so each side-by-side session reads its own.
YAML::Node CloneNode(const YAML::Node& n) { return n.IsDefined() ? YAML::Clone(n) : n; }
JobSpec IsolatedCopy(const JobSpec& job) {
  JobSpec copy = job;
  copy.root.reset(CloneNode(job.root));  // reset(), not operator=, which would write into the job's node
  for (auto& [name, node] : copy.stages) node.reset(CloneNode(job.stages.at(name)));
  for (size_t i = 0; i < copy.sessions.size(); ++i) {
    copy.sessions[i].synthetic.reset(CloneNode(job.sessions[i].synthetic));
    copy.sessions[i].synthetic_laser.reset(CloneNode(job.sessions[i].synthetic_laser));
  }
  return copy;
}

}  // namespace

int RunStages(const JobSpec& job, const RunOptions& o, StageId from, StageId to) {
  if (o.Chunked()) {
    if (from != to)
      throw ConfigError("--items and --merge run one stage: give --only STAGE", o.merge ? "--merge" : "--items");
    return RunStageChunk(job, o, from);
  }
  CheckThreads(o.threads, "--threads");
  InstallStopSignalHandlers();
  for (const auto& skipped : job.skipped_sessions)
    std::fprintf(stdout, "SKIPPED session %s: optional, its folder is missing\n", skipped.c_str());
  if (job.sessions.empty())
    throw ConfigError("no session to run (every optional session's folder is missing)", "sessions", job.file);
  const std::vector<const SessionSpec*> sessions = SelectSessions(job, o.sessions);
  const SessionSchedule plan =
      ScheduleSessions(static_cast<int>(sessions.size()), ResolveThreads(o.threads >= 0 ? o.threads : job.job.threads),
                       o.sessions_at_once >= 0 ? o.sessions_at_once : job.job.sessions_at_once);
  // One budget for the run: the cache is keyed by file, so side-by-side sessions share it safely.
  SetRunBudgets(job, plan.at_once);
  std::vector<SessionOutcome> outcomes(sessions.size());
  std::mutex out_mutex;
  std::atomic<size_t> next{0};
  std::vector<JobSpec> copies;  // made here, before any thread reads the job
  if (plan.at_once > 1)
    for (int w = 0; w < plan.at_once; ++w) copies.push_back(IsolatedCopy(job));
  auto worker = [&](int slot) {
    RunOptions mine = o;
    mine.threads = plan.threads[slot];
    const JobSpec& j = plan.at_once == 1 ? job : copies[slot];
    for (size_t i; (i = next++) < sessions.size();) {
      if (plan.at_once == 1) SetRunBudgets(job, 1);  // clears the depth cache per session
      const SessionSpec& s = j.sessions[sessions[i] - job.sessions.data()];
      outcomes[i] = RunSession(j, s, plan.at_once == 1 ? o : mine, from, to, &out_mutex);
      if (outcomes[i].interrupted) next = sessions.size();  // start no further session
    }
  };
  if (plan.at_once == 1) {
    worker(0);
  } else {
    if (!o.quiet) {
      std::string split;
      for (int t : plan.threads) split += (split.empty() ? "" : "+") + std::to_string(t);
      LogInfo(std::to_string(sessions.size()) + " sessions, " + std::to_string(plan.at_once) + " at once (threads " +
              split + ")");
    }
    std::vector<std::thread> pool;
    for (int w = 0; w < plan.at_once; ++w) pool.emplace_back(worker, w);
    for (auto& t : pool) t.join();
  }
  SetDepthCacheBudget(0);
  int code = kExitOk;
  size_t failed = 0;
  for (size_t i = 0; i < sessions.size(); ++i) {
    const SessionOutcome& r = outcomes[i];
    if (r.interrupted) std::rethrow_exception(r.interrupted);
    if (r.code != kExitOk && code == kExitOk) code = r.code;
    failed += r.code != kExitOk;
  }
  // With more than one session: each one's outcome, so a failure among many is not missed.
  if (sessions.size() > 1) {
    for (size_t i = 0; i < sessions.size(); ++i) {
      const SessionOutcome& r = outcomes[i];
      const std::string what = r.code == kExitOk ? "ok"
                               : r.error.empty() ? "FAILED in " + r.failed_stage
                                                 : "FAILED (exit " + std::to_string(r.code) + "): " + r.error;
      std::fprintf(stdout, "job: session %-20s %s\n", sessions[i]->name.c_str(), what.c_str());
    }
    std::fprintf(stdout, "job: %zu of %zu sessions failed\n", failed, sessions.size());
    std::fflush(stdout);
  }
  return code;
}

std::vector<StageState> SessionStatus(const JobSpec& job, const SessionSpec& s, const RunOptions& o) {
  std::vector<StageState> states;
  for (const StageDef* def : AllStageDefs()) {
    if (const std::string why = StageSkipReason(job, s, def->id); !why.empty()) {
      states.push_back({def->id, {Freshness::kUpToDate, "not run: " + why}});  // nothing to bring up to date
      continue;
    }
    StageState st{def->id, StageFreshness(*def, MakeStageContext(job, s, def->id, o))};
    if (st.freshness.state == Freshness::kUpToDate) {
      for (const UpstreamInput& u : def->upstream(job)) {
        RECON_CHECK(StageIndex(u.stage) < states.size());  // upstream stages come earlier in the table
        const StageState& up = states[StageIndex(u.stage)];
        if (up.freshness.state == Freshness::kUpToDate) continue;
        st.freshness.state = Freshness::kStale;
        st.freshness.reason = "upstream stage " + Identity(u.stage).name + " is not up to date";
        break;
      }
    }
    states.push_back(st);
  }
  return states;
}

}  // namespace recon
