#include "stages/registry.h"

#include <omp.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/io/depth_cache.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/synthetic_session.h"
#ifdef RECON_HAVE_EXTRACT_FRAMES
#include "stages/extract_frames/extract_frames.h"
#endif
#ifdef RECON_HAVE_CACHE_FEATURES
#include "stages/cache_features/cache_features.h"
#endif
#ifdef RECON_HAVE_FILTER_CORRESPONDENCES
#include "stages/filter_correspondences/filter_correspondences.h"
#endif
#ifdef RECON_HAVE_ALIGN_PAIRS
#include "stages/align_pairs/align_pairs.h"
#endif
#ifdef RECON_HAVE_REFINE_BUNDLE
#include "stages/refine_bundle/refine_bundle.h"
#endif
#ifdef RECON_HAVE_FUSE_MAP
#include "stages/fuse_map/fuse_map.h"
#endif

namespace recon {

const std::vector<StageSlot>& StageSlots() {
  static const std::vector<StageSlot> slots = [] {
    std::vector<StageSlot> v = {
        {"extract_frames", "10_frames", "recon-extract-frames", nullptr},
        {"cache_features", "20_features", "recon-cache-features", nullptr},
        {"filter_correspondences", "30_correspondences", "recon-filter-correspondences", nullptr},
        {"align_pairs", "40_pairwise", "recon-align-pairs", nullptr},
        {"refine_bundle", "50_refined", "recon-refine-bundle", nullptr},
        {"fuse_map", "60_map", "recon-fuse-map", nullptr},
    };
#ifdef RECON_HAVE_EXTRACT_FRAMES
    v[0].def = &ExtractFramesStage();
#endif
#ifdef RECON_HAVE_CACHE_FEATURES
    v[1].def = &CacheFeaturesStage();
#endif
#ifdef RECON_HAVE_FILTER_CORRESPONDENCES
    v[2].def = &FilterCorrespondencesStage();
#endif
#ifdef RECON_HAVE_ALIGN_PAIRS
    v[3].def = &AlignPairsStage();
#endif
#ifdef RECON_HAVE_REFINE_BUNDLE
    v[4].def = &RefineBundleStage();
#endif
#ifdef RECON_HAVE_FUSE_MAP
    v[5].def = &FuseMapStage();
#endif
    return v;
  }();
  return slots;
}

const StageSlot* FindStageSlot(const std::string& name) {
  for (const auto& s : StageSlots())
    if (s.name == name) return &s;
  return nullptr;
}

std::vector<std::string> StageNames() {
  std::vector<std::string> n;
  for (const auto& s : StageSlots()) n.push_back(s.name);
  return n;
}

int ResolveThreads(int requested) { return requested > 0 ? requested : std::max(1, omp_get_num_procs()); }

JobSpec LoadCheckedJob(const std::string& path, const std::vector<std::string>& overrides) {
  JobSpec job = LoadJob(path, overrides, StageNames());
  for (const auto& slot : StageSlots()) {
    if (!slot.def) continue;
    YAML::Emitter e;
    slot.def->resolve(job, &e);  // throws ConfigError on a bad section
  }
  for (const auto& s : job.sessions)
    if (s.source == "synthetic") ResolvedSyntheticYaml(job, s);
  return job;
}

std::string ResolvedJobYaml(const JobSpec& job, const SessionSpec& session) {
  YAML::Emitter e;
  e << YAML::Comment("fully resolved job for session " + session.name + " (every key, defaults filled in)");
  e << YAML::BeginMap;
  JobSpec one = job;
  one.sessions = {session};
  // reset(), not operator=: yaml-cpp nodes share storage, and assignment would rewrite the job's own node.
  if (session.source == "synthetic") one.sessions[0].synthetic.reset(YAML::Load(ResolvedSyntheticYaml(job, session)));
  EmitJobHead(&e, one);
  e << YAML::Key << "stages" << YAML::Value << YAML::BeginMap;
  for (const auto& slot : StageSlots()) {
    e << YAML::Key << slot.name << YAML::Value;
    if (slot.def) {
      slot.def->resolve(job, &e);
    } else {
      const YAML::Node raw = job.StageNode(slot.name);
      if (raw && raw.IsMap() && raw.size() > 0)
        e << raw;  // not built yet: kept as written, unchecked
      else
        e << YAML::Flow << YAML::BeginMap << YAML::EndMap;
    }
  }
  e << YAML::EndMap << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

void WriteResolvedJob(const JobSpec& job, const SessionSpec& session) {
  const std::string dir = job.SessionDir(session);
  MakeDirs(dir);
  WriteFileAtomic(JoinPath(dir, "job.resolved.yaml"), ResolvedJobYaml(job, session));
}

namespace {

struct CommonArgs {
  std::string job_file;
  std::vector<std::string> sessions;
  std::vector<std::string> sets;
  std::map<std::string, std::string> alias_values;  // StageDef::cli_aliases flag -> value given
  bool force = false;
  bool quiet = false;
  int threads = -1;  // -1: the job's
};

void AddCommon(CLI::App* app, CommonArgs* a, bool job_positional) {
  if (job_positional)
    app->add_option("job", a->job_file, "job file (YAML)")->required();
  else
    app->add_option("--job", a->job_file, "job file (YAML)")->required();
  app->add_option("--session", a->sessions, "run only these sessions (repeatable; default all)");
  app->add_option("--set", a->sets, "override a job key: stages.extract_frames.max_frames=10 (repeatable)");
  app->add_flag("--force", a->force, "rerun even when up to date");
  app->add_option("--threads", a->threads, "OpenMP threads (default: job.threads; 0 = all cores)")->check(CLI::NonNegativeNumber);
  app->add_flag("--quiet", a->quiet, "no progress lines");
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
std::vector<const StageDef*> BuiltStages() {
  std::vector<const StageDef*> v;
  for (const auto& s : StageSlots())
    if (s.def) v.push_back(s.def);
  return v;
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

StageContext MakeContext(const JobSpec& job, const SessionSpec& s, const StageSlot& slot, const CommonArgs& a) {
  StageContext c;
  c.job = &job;
  c.session = &s;
  c.session_dir = job.SessionDir(s);
  c.stage_dir = JoinPath(c.session_dir, slot.folder);
  c.threads = ResolveThreads(a.threads >= 0 ? a.threads : job.job.threads);
  c.force = a.force;
  c.quiet = a.quiet;
  return c;
}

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

// Runs slots [from, to] for each session; returns the exit code.
int RunRange(const JobSpec& job, const CommonArgs& a, size_t from, size_t to) {
  int code = kExitOk;
  for (const auto& skipped : job.skipped_sessions)
    std::fprintf(stdout, "SKIPPED session %s: optional, its folder is missing\n", skipped.c_str());
  if (job.sessions.empty()) throw ConfigError("no session to run (every optional session's folder is missing)", "sessions", job.file);
  const auto& slots = StageSlots();
  for (const SessionSpec* s : SelectSessions(job, a.sessions)) {
    WriteResolvedJob(job, *s);
    SetDepthCacheBudget(static_cast<size_t>(job.job.depth_cache_mb) << 20);  // empty for each session
    for (size_t i = from; i <= to; ++i) {
      const StageSlot& slot = slots[i];
      if (!slot.def) {
        // Skipped, not the end of the run: a later stage that reads this one's folder says so
        // (fuse_map with poses: odometry does not need refine_bundle).
        std::fprintf(stdout, "%-24s %-20s %-10s not built yet: skipped\n", slot.name.c_str(), s->name.c_str(), "-");
        continue;
      }
      if (!a.quiet) LogHeading(slot.name + " [" + s->name + "]");
      const StageReport r = RunStage(*slot.def, MakeContext(job, *s, slot, a));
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

size_t SlotIndex(const std::string& name, const char* flag) {
  const auto& slots = StageSlots();
  for (size_t i = 0; i < slots.size(); ++i)
    if (slots[i].name == name) return i;
  throw ConfigError("unknown stage '" + name + "'", flag);
}

void EmitRows(std::ostringstream& out, const std::vector<OptionRow>& rows, int base_indent) {
  for (const auto& r : rows) {
    const int depth = static_cast<int>(std::count(r.key.begin(), r.key.end(), '.'));
    const std::string leaf = r.key.substr(r.key.rfind('.') == std::string::npos ? 0 : r.key.rfind('.') + 1);
    std::string line = std::string(base_indent + 2 * depth, ' ') + leaf + ":";
    if (!r.is_section) line += " " + r.default_text;
    std::string comment = r.is_section ? r.help : r.type + (r.unit.empty() ? "" : ", " + r.unit) +
                                                      (r.limits.empty() ? "" : ", " + r.limits) + "; " + r.help;
    if (line.size() < 44) line += std::string(44 - line.size(), ' ');
    out << line << "  # " << comment << "\n";
  }
}

}  // namespace

std::string DefaultsYaml() {
  std::ostringstream out;
  out << "# rgbd-recon job keys: every key with its default, type, unit and meaning.\n"
         "# Generated by `build/bin/recon defaults`; tests/unit/config_defaults_test.cc keeps it equal to the\n"
         "# option structs. Relative paths resolve against the job file's folder.\n";
  out << "schema_version: 1                             # integer; job file format, this build reads 1\n";
  out << "job:\n";
  EmitRows(out, ListOptions("", JobOptions{}), 2);
  out << "sessions:                                     # list, one entry per recorded session\n";
  out << "  - name: example                             # string; folder under the workspace: letters, digits, _ - . only\n";
  out << "    source: tum                               # string, one of tum|sevenscenes|open3d|synthetic; layout of the folder\n";
  out << "    path: ../shared/data/tum_fr1_desk_9frames # path; session folder (synthetic: where it is rendered, default <workspace>/<name>/00_source)\n";
  out << "    optional: false                           # boolean; skip the session (with a note) when its path does not exist\n";
  out << "    camera: from_source                       # from_source, or {fx, fy, cx, cy (px), width, height (px), distortion: [k1, k2, p1, p2, k3]}\n";
  out << "    depth_scale: 0                            # number, raw units per metre; 0 = the source's (TUM 5000, 7-Scenes/Open3D 1000)\n";
  out << "    frames:                                   # which listed frames to use\n";
  EmitRows(out, ListOptions("", FrameRangeOptions{}), 6);
  out << "    synthetic:                                # only with source: synthetic\n";
  EmitRows(out, SyntheticOptionRows(), 6);
  out << "stages:\n";
  for (const auto& slot : StageSlots()) {
    if (!slot.def) {
      out << "  " << slot.name << ": {}" << std::string(std::max<int>(1, 42 - 4 - (int)slot.name.size()), ' ')
          << "  # not built yet\n";
      continue;
    }
    out << "  " << slot.name << ":" << std::string(std::max<int>(1, 42 - 3 - (int)slot.name.size()), ' ') << "  # "
        << slot.def->summary << "\n";
    EmitRows(out, slot.def->list_options(), 4);
  }
  return out.str();
}

namespace {

// A build for x86-64-v3 (CMake RECON_ARCH, the default) dies with SIGILL on an older CPU; say why
// instead. Compiled for the x86-64 baseline itself, and called before anything else.
__attribute__((target("arch=x86-64"))) void CheckCpuSupportsBuild() {
#if defined(__x86_64__) && defined(__AVX2__)
  __builtin_cpu_init();
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) {
    std::fputs("error: this rgbd-recon build uses AVX2/FMA instructions (cmake RECON_ARCH=x86-64-v3), which this "
               "CPU lacks; rebuild with cmake -DRECON_ARCH=x86-64\n",
               stderr);
    std::exit(kExitUsage);
  }
#endif
}

// libgomp's idle threads spin before they sleep (OMP_WAIT_POLICY active) and take the cores from
// the threads that work, notably fuse_map's frame decoders: fuse_map on the default job's synthetic
// session 27.5 frames/s spinning, 31.9 passive (median of 3, 2 threads). libgomp reads the variable
// once, when it loads, so a process started without it re-executes itself with it set (a user's
// own setting is kept; if the re-execution fails the process goes on as it is).
void PreferPassiveOpenMpWait(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  ::setenv("OMP_WAIT_POLICY", "passive", 1);
  ::execv("/proc/self/exe", argv);
}

}  // namespace

int StageMain(const std::string& stage, int argc, char** argv) {
  CheckCpuSupportsBuild();
  PreferPassiveOpenMpWait(argv);
  const StageSlot* slot = FindStageSlot(stage);
  RECON_CHECK(slot && slot->def);
  CLI::App app{slot->binary + ": " + slot->def->summary};
  app.set_version_flag("--version", std::string("rgbd-recon ") + RECON_VERSION);
  CommonArgs a;
  AddCommon(&app, &a, false);
  AddAliases(&app, &a, {slot->def});
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : kExitUsage;
  }
  ApplyAliases(&a, {slot->def});
  return Guard([&] {
    const JobSpec job = LoadCheckedJob(a.job_file, a.sets);
    const size_t i = SlotIndex(stage, "stage");
    return RunRange(job, a, i, i);
  });
}

int ReconMain(int argc, char** argv) {
  CheckCpuSupportsBuild();
  PreferPassiveOpenMpWait(argv);
  CLI::App app{"recon: rgbd-recon driver (stages run in order over on-disk artifacts)"};
  app.set_version_flag("--version", std::string("rgbd-recon ") + RECON_VERSION);
  app.require_subcommand(1);
  CommonArgs run_args, status_args;
  std::string until, from, only;
  CLI::App* run = app.add_subcommand("run", "run the stages for every session, skipping those up to date");
  AddCommon(run, &run_args, true);
  run->add_option("--until", until, "last stage to run");
  run->add_option("--from", from, "first stage to run (earlier ones must be complete)");
  run->add_option("--only", only, "run just this stage");
  CLI::App* status = app.add_subcommand("status", "list each stage as up to date, stale (and why) or missing");
  AddCommon(status, &status_args, true);
  AddAliases(run, &run_args, BuiltStages());
  AddAliases(status, &status_args, BuiltStages());
  std::string eval_est, eval_gt, eval_json;
  TrajectoryMetricsOptions eval_opts;
  CLI::App* eval = app.add_subcommand("eval", "ATE/RPE (TUM protocol) of a TUM trajectory against a reference");
  eval->add_option("estimate", eval_est, "estimated trajectory (TUM text)")->required();
  eval->add_option("reference", eval_gt, "reference trajectory (TUM text)")->required();
  eval->add_option("--json", eval_json, "also write the metrics as JSON to this file");
  eval->add_option("--max-dt", eval_opts.max_dt_s, "association tolerance, s (default 0.02)");
  eval->add_flag("--sim3", eval_opts.with_scale, "align in Sim(3)");
  CLI::App* defaults = app.add_subcommand("defaults", "print every job key with default, unit and meaning");
  CLI::App* stages = app.add_subcommand("stages", "list the stages, their folders and whether they are built");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : kExitUsage;
  }
  ApplyAliases(&run_args, BuiltStages());
  ApplyAliases(&status_args, BuiltStages());
  return Guard([&]() -> int {
    if (defaults->parsed()) {
      std::fputs(DefaultsYaml().c_str(), stdout);
      return kExitOk;
    }
    if (eval->parsed()) {
      const TrajectoryEvaluation ev = EvaluateTrajectory(ReadTumTrajectory(eval_est), ReadTumTrajectory(eval_gt), eval_opts);
      std::fputs(TrajectoryEvaluationToText(ev).c_str(), stdout);
      if (!eval_json.empty()) WriteFileAtomic(eval_json, TrajectoryEvaluationToJson(ev) + "\n");
      return kExitOk;
    }
    if (stages->parsed()) {
      for (const auto& s : StageSlots())
        std::printf("%-24s %-20s %-30s %s\n", s.name.c_str(), s.folder.c_str(), s.binary.c_str(),
                    s.def ? s.def->summary.c_str() : "(not built yet)");
      return kExitOk;
    }
    if (run->parsed()) {
      const JobSpec job = LoadCheckedJob(run_args.job_file, run_args.sets);
      size_t a = 0, b = StageSlots().size() - 1;
      if (!only.empty()) {
        if (!from.empty() || !until.empty()) throw ConfigError("--only excludes --from and --until", "--only");
        a = b = SlotIndex(only, "--only");
      }
      if (!from.empty()) a = SlotIndex(from, "--from");
      if (!until.empty()) b = SlotIndex(until, "--until");
      if (a > b) throw ConfigError("--from " + from + " comes after --until " + until, "--from");
      return RunRange(job, run_args, a, b);
    }
    const JobSpec job = LoadCheckedJob(status_args.job_file, status_args.sets);
    for (const SessionSpec* s : SelectSessions(job, status_args.sessions)) {
      std::printf("session %s (%s)\n", s->name.c_str(), job.SessionDir(*s).c_str());
      std::string not_current;  // first earlier stage that is not up to date
      for (const auto& slot : StageSlots()) {
        if (!slot.def) {
          std::printf("  %-24s %-12s\n", slot.name.c_str(), "not built");
          continue;
        }
        FreshnessReport f = StageFreshness(*slot.def, MakeContext(job, *s, slot, status_args));
        if (f.state == Freshness::kUpToDate && !not_current.empty()) {
          f.state = Freshness::kStale;
          f.reason = "upstream stage " + not_current + " is not up to date";
        }
        if (f.state != Freshness::kUpToDate && not_current.empty()) not_current = slot.name;
        std::printf("  %-24s %-12s %s\n", slot.name.c_str(), ToString(f.state), f.reason.c_str());
      }
    }
    return kExitOk;
  });
}

}  // namespace recon
