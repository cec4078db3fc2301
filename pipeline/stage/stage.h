// The stage framework: what a stage declares (StageDef), the context it runs in, the plan that
// decides whether it is up to date, and the report it returns.
//
// A stage declares (stages/<stage>/<stage>.cc, filled in with MakeStageDef):
//   id, schema, summary   identity from the stage table (stage_table.h), artifact schema, one line
//   upstream(job)         the stages whose folders it reads for this job, and the name under which
//                         its manifest records each one's digest
//   plan(ctx)             cheap: resolved options -> config hash, plus inputs that are not stages
//                         (extract_frames: a fingerprint of the source files). No outputs touched.
//   execute(ctx, plan)    writes the stage folder's artifacts (each atomically) and returns a report
//                         with the manifest's outputs and counts filled in.
// RunStage() adds the upstream digests to the plan, compares it with the folder's manifest, skips
// when up to date (unless --force), removes the old manifest before executing (so an interrupted
// run is never taken as complete) and writes the new manifest last.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/config/options.h"
#include "pipeline/io/manifest.h"
#include "pipeline/stage/parallel.h"
#include "pipeline/stage/progress.h"
#include "pipeline/stage/stage_table.h"

namespace recon {

struct StageContext {
  const JobSpec* job = nullptr;
  const SessionSpec* session = nullptr;
  std::string session_dir;  // <workspace>/<session>
  std::string stage_dir;    // <session_dir>/<folder>
  int threads = 1;          // resolved OpenMP thread budget (>= 1)
  bool force = false;
  bool quiet = false;  // no progress lines
  // <session_dir>/<folder of stage id>: where an upstream stage's artifacts are.
  std::string DirOf(StageId id) const;
};

struct StagePlan {
  std::string config_hash;                    // SHA-256 over stage name + resolved options + session
  std::map<std::string, std::string> inputs;  // input name -> digest
};

// One item (frame, pair) that failed, with a reason code ("missing_depth", "no_valid_depth", ...).
struct ItemFailure {
  int64_t item = -1;
  std::string reason;
  std::string detail;
};

enum class StageStatus { kOk, kUpToDate, kFailed };
const char* ToString(StageStatus s);

struct StageReport {
  std::string stage;
  std::string session;
  StageStatus status = StageStatus::kOk;
  std::string summary;  // one line
  Manifest manifest;    // outputs, counts, timings (written by RunStage)
  std::vector<ItemFailure> failures;
  double wall_s = 0;
};

// An upstream stage a stage reads, and the key of its digest in the stage's manifest `inputs`.
struct UpstreamInput {
  UpstreamInput(StageId s, std::string in, std::string h = "") : stage(s), input(std::move(in)), hint(std::move(h)) {}
  StageId stage;
  std::string input;  // e.g. "frames"
  std::string hint;   // appended to the "run stage ... first" error when its folder is incomplete
};

struct StageDef {
  StageId id = StageId::kExtractFrames;
  std::string producer;  // producer version: rgbd-recon version + artifact schema of this stage
  std::string summary;   // one line for --help and `recon stages`
  // Command-line shorthands of option keys, e.g. {"--poses", "stages.fuse_map.poses", help}: on the
  // stage's executable and on `recon run` / `recon status`, `--poses X` is `--set key=X`.
  struct CliAlias {
    std::string flag, key, help;
  };
  std::vector<CliAlias> cli_aliases;
  // The stages whose folders the stage reads under this job (throws ConfigError on a bad job).
  std::function<std::vector<UpstreamInput>(const JobSpec&)> upstream;
  std::function<StagePlan(const StageContext&)> plan;
  std::function<StageReport(const StageContext&, const StagePlan&)> execute;
  // Binds and checks the options (throws ConfigError); returns their resolved YAML (a map).
  std::function<void(const JobSpec&, YAML::Emitter*)> resolve;
  // Every option key (relative to stages.<name>) with type, default, unit, meaning.
  std::function<std::vector<OptionRow>()> list_options;

  const std::string& name() const { return Identity(id).name; }
  const std::string& folder() const { return Identity(id).folder; }
  const std::string& binary() const { return Identity(id).binary; }
};

// Digest of the stage's config: name, producer, resolved options YAML, and the session's
// resolved spec text (so a changed path or camera reruns everything downstream).
std::string ConfigHash(const std::string& stage, const std::string& options_yaml, const SessionSpec& session);

// The options of stage `stage` from the job: its section bound with ReadOptions, then Check().
template <class O> O StageOptionsFromJob(const JobSpec& job, StageId stage) {
  O o;
  const std::string& name = Identity(stage).name;
  ReadOptions(job.StageNode(name), "stages." + name, job.file, &o);
  o.Check();
  return o;
}

// A StageDef with the parts every stage shares filled in: producer "rgbd-recon <version> <schema>",
// a fixed upstream list, resolve / list_options from the options type O and its from-job function,
// and a plan whose config hash covers the resolved options and the session (a stage whose hash
// covers more sets its own plan).
template <class O>
StageDef MakeStageDef(StageId id, const std::string& schema, std::string summary, std::vector<UpstreamInput> upstream,
                      O (*from_job)(const JobSpec&)) {
  StageDef d;
  d.id = id;
  d.producer = std::string("rgbd-recon ") + RECON_VERSION + " " + schema;
  d.summary = std::move(summary);
  d.upstream = [upstream](const JobSpec&) { return upstream; };
  d.plan = [id, from_job](const StageContext& ctx) {
    StagePlan p;
    p.config_hash = ConfigHash(Identity(id).name, OptionsToYaml(from_job(*ctx.job)), *ctx.session);
    return p;
  };
  d.resolve = [from_job](const JobSpec& job, YAML::Emitter* e) {
    O o = from_job(job);
    EmitOptions(e, o);
  };
  d.list_options = [] {
    O defaults;  // default member initialisers (not O{}: GCC 12 warns on aggregates with a base)
    return ListOptions("", defaults);
  };
  return d;
}

// Marks the report failed (and says so in its summary) when failed / total > max_fraction.
void FailAboveFraction(int64_t failed, int64_t total, double max_fraction, const std::string& what,
                       StageReport* report);

// The stage's own plan plus the digests of its upstream stages. Throws InputError naming the
// folder and the stage to run when an upstream folder is incomplete.
StagePlan PlanStage(const StageDef& def, const StageContext& ctx);
// Plan, compare with the manifest, execute if needed, write the manifest. Throws ReconError on a
// bad job or input that stops the whole stage; per-item problems are in report.failures.
StageReport RunStage(const StageDef& def, const StageContext& ctx);
FreshnessReport StageFreshness(const StageDef& def, const StageContext& ctx);

// Digest of an upstream stage's folder (its manifest's digest); throws InputError naming the
// folder and what to run when it is missing or corrupt.
std::string UpstreamDigest(const StageContext& ctx, StageId upstream);

}  // namespace recon
