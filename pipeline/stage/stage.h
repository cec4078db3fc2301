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
//
// Item ranges (chunks): a stage whose work is a list of independent items (frames, pairs) may
// declare its execute in two halves, compute_items (the items of a range -> one ItemRecord each)
// and finish_items (the records of every item in order -> the summary tables and the manifest's
// outputs and counts); execute is then finish(compute(all)). `recon-<stage> --items F:L` runs the
// compute half over [F, L] and writes <stage dir>/parts/F-L.yaml (RunStageItems); `--merge` reads
// the parts, checks they cover every item once with this job's plan, and runs the same finish half
// (MergeStageParts), so a merged folder is byte-identical to a whole run however it was split.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/config/options.h"
#include "pipeline/config/stage_common.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/manifest.h"
#include "pipeline/stage/parallel.h"
#include "pipeline/stage/progress.h"
#include "pipeline/stage/stage_table.h"

namespace recon {

// Items [first, last] of a stage's item list (0-based, inclusive); last < 0 = every item.
struct ItemRange {
  int64_t first = 0, last = -1;
  bool All() const { return first == 0 && last < 0; }
};
// "F:L" -> {F, L}; throws ConfigError naming flag on anything else.
ItemRange ParseItemRange(const std::string& text, const char* flag);

struct StageContext {
  const JobSpec* job = nullptr;
  const SessionSpec* session = nullptr;
  std::string session_dir;  // <workspace>/<session>
  std::string stage_dir;    // <session_dir>/<folder>
  int threads = 1;          // resolved OpenMP thread budget (>= 1)
  bool force = false;
  bool quiet = false;  // no progress lines
  ItemRange items;     // the items to compute (stages with compute_items); default all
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

// What one item contributed: its artifacts' digests, its row of each summary table (text with
// the newline), and named numbers the finish half sums (counts, timings). Round-trips through a
// part file exactly (doubles in shortest round-trip form).
struct ItemRecord {
  int64_t item = -1;
  std::map<std::string, std::string> outputs;  // file relative to the stage folder -> SHA-256
  std::map<std::string, std::string> rows;     // table file -> this item's row
  std::map<std::string, double> values;
  ItemFailure failure;  // reason empty: none
};
// The records of a range of items plus what is not per item (timings summed over parts).
struct ItemBatch {
  int64_t total = 0;  // items of the whole stage
  ItemRange range;    // computed range (clamped to total)
  std::vector<ItemRecord> records;
  std::map<std::string, double> timings_s;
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
  // Optional halves of execute for stages that run item ranges (see the top of this file): both
  // set, or neither. compute_items computes ctx.items (clamped to the item count).
  std::function<ItemBatch(const StageContext&, const StagePlan&)> compute_items;
  std::function<StageReport(const StageContext&, const StagePlan&, const ItemBatch&)> finish_items;
  bool SupportsItems() const { return compute_items && finish_items; }
  // Optional, for executors that size chunks before the stage runs: an upper bound on the item
  // count read from the folder of stage item_bound_from (-1 when that folder is not complete),
  // valid while that stage is up to date whatever the stages between do.
  std::function<int64_t(const StageContext&)> item_bound;
  StageId item_bound_from = StageId::kExtractFrames;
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
    std::vector<OptionRow> rows = ListOptions("", defaults);
    for (OptionRow& r : ListOptions("", StageCommonOptions{})) rows.push_back(std::move(r));  // every stage's
    return rows;
  };
  return d;
}

// Marks the report failed (and says so in its summary) when failed / total > max_fraction.
void FailAboveFraction(int64_t failed, int64_t total, double max_fraction, const std::string& what,
                       StageReport* report);

// The stage's own plan plus the digests of its upstream stages. Throws InputError naming the
// folder and the stage to run when an upstream folder is incomplete.
StagePlan PlanStage(const StageDef& def, const StageContext& ctx);
// The stage's own memory budget from stages.<stage>.memory_budget_mb, divided between the sessions
// run side by side (bytes 0 when the key is 0: the job's budget applies). RunStage installs it.
StageMemoryBudget StageMemoryBudgetOf(const JobSpec& job, StageId stage);
// Plan, compare with the manifest, execute if needed, write the manifest. Throws ReconError on a
// bad job or input that stops the whole stage; per-item problems are in report.failures.
StageReport RunStage(const StageDef& def, const StageContext& ctx);
// Computes ctx.items only and writes <stage dir>/parts/<first>-<last>.yaml (no manifest; the
// folder's old manifest is removed). Returns the part's path ("" when the range starts past the
// last item, which a cluster chunk sized for more items can do). ConfigError when the stage has no
// item ranges.
std::string RunStageItems(const StageDef& def, const StageContext& ctx, StageReport* report);
// Joins the parts into the stage's tables and manifest, then removes parts/. Throws InputError
// naming the part that is missing, overlaps another, or was made with another plan.
StageReport MergeStageParts(const StageDef& def, const StageContext& ctx);
// <stage dir>/parts, and its removal (with every part in it).
std::string PartsDir(const StageContext& ctx);
void RemoveParts(const StageContext& ctx);
// The report's stage, session and wall time; unless it failed, the manifest's identity (plan,
// producer), total time and failed_items, and the manifest written.
void FinishStageReport(const StageDef& def, const StageContext& ctx, const StagePlan& plan,
                       std::chrono::steady_clock::time_point t0, StageReport* report);
// The range of chunk c when a stage's items are split every `per_chunk` items.
ItemRange ChunkRange(int64_t chunk, int64_t per_chunk);
FreshnessReport StageFreshness(const StageDef& def, const StageContext& ctx);

// Digest of an upstream stage's folder (its manifest's digest); throws InputError naming the
// folder and what to run when it is missing or corrupt.
std::string UpstreamDigest(const StageContext& ctx, StageId upstream);

}  // namespace recon
