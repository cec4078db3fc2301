#include "apps/cli/cli.h"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <map>
#include <set>

#include "apps/cli/help.h"
#include "apps/cli/places_command.h"
#include "apps/cli/process_setup.h"
#include "pipeline/core/error.h"
#include "pipeline/driver/defaults_yaml.h"
#include "pipeline/driver/executor.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/driver/stage_list.h"
#include "pipeline/eval/report.h"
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
  app->add_option("--session,--sessions", a->run.sessions,
                  "run only these sessions: names or globs such as 'tum_*' (repeatable; default all)");
  app->add_option("--set", a->sets, "override a job key: stages.extract_frames.max_frames=10 (repeatable)");
  app->add_flag("--force", a->run.force, "rerun even when up to date");
  app->add_option("--threads", a->run.threads, "OpenMP threads (default: job.threads; 0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  app->add_option_function<int>(
         "--memory-budget-mb", [a](int mb) { a->sets.push_back("job.memory_budget_mb=" + std::to_string(mb)); },
         "largest allocation a stage may make, MB (= --set job.memory_budget_mb=N; 0 = 75 % of the memory)")
      ->check(CLI::NonNegativeNumber);
  app->add_flag("--quiet", a->run.quiet, "no progress lines");
  app->add_flag("--wait-lock", a->run.wait_lock, "when another run works on a session, wait for it instead of failing");
}

// --items FIRST:LAST and --merge (stages with item ranges; on `recon run` with --only STAGE).
struct ItemArgs {
  std::string items;
};
void AddItemFlags(CLI::App* app, CommonArgs* a, ItemArgs* i) {
  app->add_option("--items", i->items,
                  "compute only items FIRST:LAST (0-based, inclusive) of the stage into <stage dir>/parts/ "
                  "(no manifest; see --merge)");
  app->add_flag("--merge", a->run.merge, "join the stage's parts (--items) into its tables and manifest");
}
void ApplyItemFlags(const ItemArgs& i, CommonArgs* a) {
  if (!i.items.empty()) a->run.items = ParseItemRange(i.items, "--items");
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
  if (!id) {
    std::string list;
    for (const std::string& n : StageNames()) list += (list.empty() ? "" : ", ") + n;
    throw ConfigError("unknown stage '" + name + "'; stages: " + list, flag);
  }
  return *id;
}

// What the executors submitted for the job, by (session, stage) (none for a local job).
std::map<std::pair<std::string, StageId>, SubmittedTask> SubmittedTasks(const JobSpec& job) {
  std::map<std::pair<std::string, StageId>, SubmittedTask> out;
  for (const std::string& name : ExecutorNames())
    for (const SubmittedTask& t : MakeExecutor(name)->Submitted(job)) out[{t.session, t.stage}] = t;
  return out;
}

// "  [slurm 12_0 FAILED exit 1:0 log PATH]" after a stage's status line; a task that ended
// COMPLETED while the stage is not up to date is flagged (a launch can fail and still report 0:0).
std::string SubmittedNote(const SubmittedTask& t, Freshness f) {
  std::string note = "  [" + t.job_id + " " + t.state;
  const bool ended_badly = !t.Active() && t.state != "COMPLETED";
  if (ended_badly) note += " exit " + t.exit_code;
  if (t.state == "COMPLETED" && f != Freshness::kUpToDate) note += " but the stage is not up to date";
  if (ended_badly || (!t.Active() && f != Freshness::kUpToDate))
    note += FileExists(t.log) ? " log " + t.log : std::string(" never started");
  return note + "]";
}

int PrintStatus(const CommonArgs& a) {
  const JobSpec job = LoadCheckedJob(a.job_file, a.sets);
  const auto submitted = SubmittedTasks(job);
  for (const SessionSpec* s : SelectSessions(job, a.run.sessions)) {
    std::printf("session %s (%s)\n", s->name.c_str(), job.SessionDir(*s).c_str());
    if (const std::optional<long> pid = WorkspaceLock::Holder(job.SessionDir(*s)))
      std::printf("  a run is in progress (pid %ld): the states below are changing\n", *pid);
    for (const StageState& st : SessionStatus(job, *s, a.run)) {
      const auto it = submitted.find({s->name, st.stage});
      const std::string note = it == submitted.end() ? "" : SubmittedNote(it->second, st.freshness.state);
      std::printf("  %-24s %-12s %s%s\n", Identity(st.stage).name.c_str(), ToString(st.freshness.state),
                  st.freshness.reason.c_str(), note.c_str());
    }
  }
  return kExitOk;
}

// `recon run --executor NAME` and the cluster settings (the same keys as job.slurm).
struct ExecutorArgs {
  std::string name = "local";
  ExecutorSettings settings;
};
void AddExecutorFlags(CLI::App* run, ExecutorArgs* e) {
  run->add_option("--executor", e->name, "where the stages run: local (default) or slurm (one job array per stage)");
  run->add_option("--partition", e->settings.slurm.partition, "slurm: partition (= job.slurm.partition)");
  run->add_option("--account", e->settings.slurm.account, "slurm: account (= job.slurm.account)");
  run->add_option("--time", e->settings.slurm.time, "slurm: time limit per array task (= job.slurm.time)");
  run->add_option("--qos", e->settings.slurm.qos, "slurm: quality of service (= job.slurm.qos)");
  run->add_flag("--wait", e->settings.wait, "slurm: wait until every submitted task has ended");
}

int CancelSubmitted(const CommonArgs& a) {
  const JobSpec job = LoadCheckedJob(a.job_file, a.sets);
  int n = 0;
  for (const std::string& name : ExecutorNames()) n += MakeExecutor(name)->Cancel(job);
  std::printf("cancelled %d queued or running task%s\n", n, n == 1 ? "" : "s");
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

// <workspace>/report/ and each session's report/ (pipeline/eval/report.h), from what is on disk.
// With print, the paths and the time taken go to stdout.
void WriteReports(const JobSpec& job, bool print) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<ReportStage> stages;
  for (const StageDef* d : AllStageDefs()) {
    // A stage that no session of the job runs (calibrate_extrinsics on RGB-D jobs) is not a missing one.
    const bool runs = std::any_of(job.sessions.begin(), job.sessions.end(),
                                  [&](const SessionSpec& s) { return StageSkipReason(job, s, d->id).empty(); });
    if (runs) stages.push_back({d->name(), d->folder()});
  }
  std::vector<ReportSession> sessions;
  for (const SessionSpec& s : job.sessions) sessions.push_back({s.name, job.SessionDir(s), SourceName(s.source)});
  WriteJobReport(job.job.name, job.job.workspace, sessions, job.skipped_sessions, stages);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (print)
    std::printf("report %s (%.2f s)\n", JoinPath(JoinPath(job.job.workspace, "report"), "index.html").c_str(), s);
}

int PrintReport(const CommonArgs& a) {
  WriteReports(LoadCheckedJob(a.job_file, a.sets), true);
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
  ItemArgs items;
  if (def.SupportsItems()) AddItemFlags(&app, &a, &items);
  if (const int rc = Parse(&app, argc, argv); rc >= 0) return rc;
  ApplyAliases(&a, {&def});
  return Guard([&] {
    ApplyItemFlags(items, &a);
    return RunStages(LoadCheckedJob(a.job_file, a.sets), a.run, stage, stage);
  });
}

int ReconMain(int argc, char** argv) {
  CheckCpuSupportsBuild();
  PreferPassiveOpenMpWait(argv);
  CLI::App app{"recon: rgbd-recon driver (stages run in order over on-disk artifacts)", "recon"};
  app.set_version_flag("--version", std::string("rgbd-recon ") + RECON_VERSION);
  app.require_subcommand(1);
  CommonArgs run_args, status_args, cancel_args, report_args, verify_args;
  ExecutorArgs exec_args;
  std::string until, from, only;
  CLI::App* run = app.add_subcommand("run", "run the stages for every session, skipping those up to date");
  AddCommon(run, &run_args, true);
  run->add_option("--until", until, "last stage to run");
  run->add_option("--from", from, "first stage to run (earlier ones must be complete)");
  run->add_option("--only", only, "run just this stage");
  run->add_option("--sessions-at-once", run_args.run.sessions_at_once,
                  "sessions run side by side within the thread budget (= job.sessions_at_once; 0 = auto)")
      ->check(CLI::NonNegativeNumber);
  CLI::App* status = app.add_subcommand("status", "list each stage as up to date, stale (and why) or missing");
  AddCommon(status, &status_args, true);
  AddExecutorFlags(run, &exec_args);
  ItemArgs run_items;
  AddItemFlags(run, &run_args, &run_items);
  CLI::App* cancel = app.add_subcommand("cancel", "cancel the job's cluster tasks that are still queued or running");
  cancel->add_option("job", cancel_args.job_file, "job file (YAML)")->required();
  cancel->add_option("--set", cancel_args.sets, "override a job key (as given to recon run)");
  CLI::App* report = app.add_subcommand("report", "write the HTML report and metrics.json of the job and each session");
  report->add_option("job", report_args.job_file, "job file (YAML)")->required();
  report->add_option("--set", report_args.sets, "override a job key (as for run)");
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
  PlacesArgs places_args;
  CLI::App* places = AddPlacesCommand(&app, &places_args);
  std::string help_topic, shell;
  CLI::App* help = app.add_subcommand("help", "this overview, or a page: recon help TOPIC | COMMAND");
  help->add_option("topic", help_topic, "stages, job, artifacts, sessions, exit-codes, or a command");
  bool help_man = false;
  help->add_flag("--man", help_man, "print all of it as the recon(1) man page (roff)");
  CLI::App* completion = app.add_subcommand("completion", "print a shell completion script (bash)");
  completion->add_option("shell", shell, "bash")->required()->check(CLI::IsMember({"bash"}));
  if (const std::string unknown = UnknownSubcommand(app, argc, argv); !unknown.empty()) {
    std::fprintf(stderr, "error: %s\n", unknown.c_str());
    return kExitUsage;
  }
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
    if (places->parsed()) return RunPlacesCommand(places_args);
    if (help->parsed()) {
      std::fputs((help_man ? ManPage(app) : HelpPage(app, help_topic)).c_str(), stdout);
      return kExitOk;
    }
    if (completion->parsed()) {
      std::fputs(BashCompletion(app).c_str(), stdout);
      return kExitOk;
    }
    if (status->parsed()) return PrintStatus(status_args);
    if (cancel->parsed()) return CancelSubmitted(cancel_args);
    if (report->parsed()) return PrintReport(report_args);
    if (verify->parsed()) return VerifyOutputs(verify_args);
    ApplyItemFlags(run_items, &run_args);
    const JobSpec job = LoadCheckedJob(run_args.job_file, run_args.sets);
    StageId a = StageTable().front().id, b = StageTable().back().id;
    if (!only.empty()) {
      if (!from.empty() || !until.empty()) throw ConfigError("--only excludes --from and --until", "--only");
      a = b = StageNamed(only, "--only");
    }
    if (!from.empty()) a = StageNamed(from, "--from");
    if (!until.empty()) b = StageNamed(until, "--until");
    if (StageIndex(a) > StageIndex(b)) throw ConfigError("--from " + from + " comes after --until " + until, "--from");
    if (run_args.run.Chunked() && exec_args.name != "local")
      throw ConfigError("--items and --merge run here (--executor local); job.slurm.items_per_task chunks on a cluster",
                        "--items");
    exec_args.settings.overrides = run_args.sets;
    const int rc = MakeExecutor(exec_args.name, exec_args.settings)->Run(job, run_args.run, a, b);
    // Submitted, not done (`recon report` once the tasks end), or a part of a stage: no report.
    if (exec_args.name != "local" || run_args.run.Chunked()) return rc;
    try {
      WriteReports(job, !run_args.run.quiet);
    } catch (const ReconError& e) {  // the stages' outcome stays the exit code
      std::fprintf(stderr, "error: report not written: %s\n", e.what());
    }
    return rc;
  });
}

}  // namespace recon
