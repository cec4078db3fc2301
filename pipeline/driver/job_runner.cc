#include "pipeline/driver/job_runner.h"

#include <omp.h>

#include <algorithm>
#include <cstdio>

#include "pipeline/core/error.h"
#include "pipeline/driver/stage_list.h"
#include "pipeline/io/depth_cache.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/workspace_lock.h"
#include "pipeline/sources/synthetic_laser.h"
#include "pipeline/stage/interrupt.h"
#include "pipeline/sources/synthetic_session.h"

namespace recon {

int ResolveThreads(int requested) { return requested > 0 ? requested : std::max(1, omp_get_num_procs()); }

JobSpec LoadCheckedJob(const std::string& path, const std::vector<std::string>& overrides) {
  JobSpec job = LoadJob(path, overrides, StageNames());
  try {
    for (const StageDef* def : AllStageDefs()) {
      YAML::Emitter e;
      def->resolve(job, &e);  // throws ConfigError on a bad section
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
  if (names.empty()) {
    for (const auto& s : job.sessions) out.push_back(&s);
    return out;
  }
  for (const auto& n : names) {
    const SessionSpec* s = job.FindSession(n);
    if (!s) throw ConfigError("no session named '" + n + "' in the job", "--session", job.file);
    out.push_back(s);
  }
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
    if (rig || job.stages.count(Identity(stage).name)) return "";
    return "not a camera_lidar session";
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
    SetDepthCacheBudget(static_cast<size_t>(job.job.depth_cache_mb) << 20);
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

int RunStages(const JobSpec& job, const RunOptions& o, StageId from, StageId to) {
  if (o.Chunked()) {
    if (from != to)
      throw ConfigError("--items and --merge run one stage: give --only STAGE", o.merge ? "--merge" : "--items");
    return RunStageChunk(job, o, from);
  }
  int code = kExitOk;
  CheckThreads(o.threads, "--threads");
  InstallStopSignalHandlers();
  for (const auto& skipped : job.skipped_sessions)
    std::fprintf(stdout, "SKIPPED session %s: optional, its folder is missing\n", skipped.c_str());
  if (job.sessions.empty())
    throw ConfigError("no session to run (every optional session's folder is missing)", "sessions", job.file);
  for (const SessionSpec* s : SelectSessions(job, o.sessions)) {
    const WorkspaceLock lock(job.SessionDir(*s), o.wait_lock);  // one run per session folder
    RemoveTempFiles(job.SessionDir(*s), /*recursive=*/false);   // job.resolved.yaml's; stage folders: RunStage
    WriteResolvedJob(job, *s);
    SetDepthCacheBudget(static_cast<size_t>(job.job.depth_cache_mb) << 20);  // empty for each session
    for (size_t i = StageIndex(from); i <= StageIndex(to); ++i) {
      const StageDef& def = *AllStageDefs()[i];
      if (const std::string why = StageSkipReason(job, *s, def.id); !why.empty()) {
        std::fprintf(stdout, "%-24s %-20s %-10s %s\n", def.name().c_str(), s->name.c_str(), "skipped", why.c_str());
        if (s->source == SourceType::kCameraLidar) break;  // nothing after calibrate_extrinsics runs for a rig
        continue;
      }
      if (!o.quiet) LogHeading(def.name() + " [" + s->name + "]");
      const StageReport r = RunStage(def, MakeStageContext(job, *s, def.id, o));
      PrintReport(r);
      if (r.status == StageStatus::kFailed) {
        code = kExitStageFailed;
        break;
      }
    }
  }
  SetDepthCacheBudget(0);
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
