#include "apps/cli/cli.h"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <functional>
#include <map>
#include <set>

#include "apps/cli/process_setup.h"
#include "pipeline/core/error.h"
#include "pipeline/driver/defaults_yaml.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/driver/stage_list.h"
#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/workspace_lock.h"
#include "pipeline/stage/verify.h"

namespace recon {
namespace {

struct CommonArgs {
  std::string job_file;
  std::vector<std::string> sets;
  std::map<std::string, std::string> alias_values;  // StageDef::cli_aliases flag -> value given
  RunOptions run;
};

void AddCommon(CLI::App* app, CommonArgs* a, bool job_positional) {
  if (job_positional)
    app->add_option("job", a->job_file, "job file (YAML)")->required();
  else
    app->add_option("--job", a->job_file, "job file (YAML)")->required();
  app->add_option("--session", a->run.sessions, "run only these sessions (repeatable; default all)");
  app->add_option("--set", a->sets, "override a job key: stages.extract_frames.max_frames=10 (repeatable)");
  app->add_flag("--force", a->run.force, "rerun even when up to date");
  app->add_option("--threads", a->run.threads, "OpenMP threads (default: job.threads; 0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  app->add_flag("--quiet", a->run.quiet, "no progress lines");
  app->add_flag("--wait-lock", a->run.wait_lock, "when another run works on a session, wait for it instead of failing");
}

// The option shorthands of the given stages (the first stage declaring a flag owns it).
void AddAliases(CLI::App* app, CommonArgs* a, const std::vector<const StageDef*>& defs) {
  for (const StageDef* d : defs)
    for (const auto& al : d->cli_aliases)
      if (!app->get_option_no_throw(al.flag))
        app->add_option(al.flag, a->alias_values[al.flag], al.help + " (= --set " + al.key + "=VALUE)");
}
// After parsing: every shorthand given becomes a --set override, after the explicit ones.
void ApplyAliases(CommonArgs* a, const std::vector<const StageDef*>& defs) {
  std::set<std::string> done;
  for (const StageDef* d : defs)
    for (const auto& al : d->cli_aliases) {
      const auto it = a->alias_values.find(al.flag);
      if (it == a->alias_values.end() || it->second.empty() || !done.insert(al.flag).second) continue;
      a->sets.push_back(al.key + "=" + it->second);
    }
}

int Guard(const std::function<int()>& body) {
  try {
    return body();
  } catch (const ReconError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return e.exit_code();
  } catch (const YAML::Exception& e) {
    std::fprintf(stderr, "error: YAML: %s\n", e.what());
    return kExitUsage;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return kExitStageFailed;
  }
}

// Parses; returns -1 to go on, or the exit code (--help, --version, a usage error).
int Parse(CLI::App* app, int argc, char** argv) {
  try {
    app->parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app->exit(e);
    return rc == 0 ? 0 : kExitUsage;
  }
  return -1;
}

StageId StageNamed(const std::string& name, const char* flag) {
  const std::optional<StageId> id = FindStageId(name);
  if (!id) throw ConfigError("unknown stage '" + name + "'", flag);
  return *id;
}

int PrintStatus(const CommonArgs& a) {
  const JobSpec job = LoadCheckedJob(a.job_file, a.sets);
  for (const SessionSpec* s : SelectSessions(job, a.run.sessions)) {
    std::printf("session %s (%s)\n", s->name.c_str(), job.SessionDir(*s).c_str());
    if (const std::optional<long> pid = WorkspaceLock::Holder(job.SessionDir(*s)))
      std::printf("  a run is in progress (pid %ld): the states below are changing\n", *pid);
    for (const StageState& st : SessionStatus(job, *s, a.run))
      std::printf("  %-24s %-12s %s\n", Identity(st.stage).name.c_str(), ToString(st.freshness.state),
                  st.freshness.reason.c_str());
  }
  return kExitOk;
}

// `recon verify`: every stage folder's files re-hashed against its manifest.
int VerifyOutputs(const CommonArgs& a) {
  const JobSpec job = LoadCheckedJob(a.job_file, a.sets);
  size_t bad = 0;
  for (const SessionSpec* s : SelectSessions(job, a.run.sessions)) {
    std::printf("session %s (%s)\n", s->name.c_str(), job.SessionDir(*s).c_str());
    for (const StageDef* d : AllStageDefs()) {
      const std::string dir = JoinPath(job.SessionDir(*s), d->folder());
      if (!FileExists(JoinPath(dir, kManifestName))) {
        std::printf("  %-24s not complete (no manifest)\n", d->name().c_str());
        continue;
      }
      const std::vector<OutputProblem> problems = VerifyStageOutputs(dir);
      std::printf("  %-24s %s\n", d->name().c_str(),
                  problems.empty() ? "ok: every output matches its manifest" : "DAMAGED");
      for (const OutputProblem& p : problems) std::printf("    %s: %s\n", p.path.c_str(), p.reason.c_str());
      bad += problems.size();
    }
  }
  if (bad > 0) std::fprintf(stderr, "error: %zu files do not match their manifests\n", bad);
  return bad > 0 ? kExitBadInput : kExitOk;
}

int PrintStages() {
  for (const StageDef* d : AllStageDefs())
    std::printf("%-24s %-20s %-30s %s\n", d->name().c_str(), d->folder().c_str(), d->binary().c_str(),
                d->summary.c_str());
  return kExitOk;
}

}  // namespace

int StageMain(StageId stage, int argc, char** argv) {
  CheckCpuSupportsBuild();
  PreferPassiveOpenMpWait(argv);
  const StageDef& def = StageDefinition(stage);
  CLI::App app{def.binary() + ": " + def.summary};
  app.set_version_flag("--version", std::string("rgbd-recon ") + RECON_VERSION);
  CommonArgs a;
  AddCommon(&app, &a, false);
  AddAliases(&app, &a, {&def});
  if (const int rc = Parse(&app, argc, argv); rc >= 0) return rc;
  ApplyAliases(&a, {&def});
  return Guard([&] { return RunStages(LoadCheckedJob(a.job_file, a.sets), a.run, stage, stage); });
}

int ReconMain(int argc, char** argv) {
  CheckCpuSupportsBuild();
  PreferPassiveOpenMpWait(argv);
  CLI::App app{"recon: rgbd-recon driver (stages run in order over on-disk artifacts)"};
  app.set_version_flag("--version", std::string("rgbd-recon ") + RECON_VERSION);
  app.require_subcommand(1);
  CommonArgs run_args, status_args, verify_args;
  std::string until, from, only;
  CLI::App* run = app.add_subcommand("run", "run the stages for every session, skipping those up to date");
  AddCommon(run, &run_args, true);
  run->add_option("--until", until, "last stage to run");
  run->add_option("--from", from, "first stage to run (earlier ones must be complete)");
  run->add_option("--only", only, "run just this stage");
  CLI::App* status = app.add_subcommand("status", "list each stage as up to date, stale (and why) or missing");
  AddCommon(status, &status_args, true);
  CLI::App* verify = app.add_subcommand("verify", "re-hash every stage's outputs against its manifest");
  AddCommon(verify, &verify_args, true);
  AddAliases(run, &run_args, AllStageDefs());
  AddAliases(status, &status_args, AllStageDefs());
  std::string eval_est, eval_gt, eval_json;
  TrajectoryMetricsOptions eval_opts;
  CLI::App* eval = app.add_subcommand("eval", "ATE/RPE (TUM protocol) of a TUM trajectory against a reference");
  eval->add_option("estimate", eval_est, "estimated trajectory (TUM text)")->required();
  eval->add_option("reference", eval_gt, "reference trajectory (TUM text)")->required();
  eval->add_option("--json", eval_json, "also write the metrics as JSON to this file");
  eval->add_option("--max-dt", eval_opts.max_dt_s, "association tolerance, s (default 0.02)");
  eval->add_flag("--sim3", eval_opts.with_scale, "align in Sim(3)");
  CLI::App* defaults = app.add_subcommand("defaults", "print every job key with default, unit and meaning");
  CLI::App* stages = app.add_subcommand("stages", "list the stages, their folders, executables and what they do");
  if (const int rc = Parse(&app, argc, argv); rc >= 0) return rc;
  ApplyAliases(&run_args, AllStageDefs());
  ApplyAliases(&status_args, AllStageDefs());
  return Guard([&]() -> int {
    if (defaults->parsed()) {
      std::fputs(DefaultsYaml().c_str(), stdout);
      return kExitOk;
    }
    if (eval->parsed()) {
      const TrajectoryEvaluation ev =
          EvaluateTrajectory(ReadTumTrajectory(eval_est), ReadTumTrajectory(eval_gt), eval_opts);
      std::fputs(TrajectoryEvaluationToText(ev).c_str(), stdout);
      if (!eval_json.empty()) WriteFileAtomic(eval_json, TrajectoryEvaluationToJson(ev) + "\n");
      return kExitOk;
    }
    if (stages->parsed()) return PrintStages();
    if (status->parsed()) return PrintStatus(status_args);
    if (verify->parsed()) return VerifyOutputs(verify_args);
    const JobSpec job = LoadCheckedJob(run_args.job_file, run_args.sets);
    StageId a = StageTable().front().id, b = StageTable().back().id;
    if (!only.empty()) {
      if (!from.empty() || !until.empty()) throw ConfigError("--only excludes --from and --until", "--only");
      a = b = StageNamed(only, "--only");
    }
    if (!from.empty()) a = StageNamed(from, "--from");
    if (!until.empty()) b = StageNamed(until, "--until");
    if (StageIndex(a) > StageIndex(b)) throw ConfigError("--from " + from + " comes after --until " + until, "--from");
    return RunStages(job, run_args.run, a, b);
  });
}

}  // namespace recon
