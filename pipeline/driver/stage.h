// What every stage shares: the context it runs in, the plan that decides whether it is up to
// date, the report it returns, progress lines and the per-item failure record.
//
// A stage is a pair of functions (stages/registry.h):
//   Plan(ctx)            cheap: resolved options -> config hash, and input digests (upstream
//                        manifests' digests, or a fingerprint of source files). No outputs touched.
//   Execute(ctx, plan)   writes the stage folder's artifacts (each atomically) and returns a
//                        report with the manifest's outputs/counts filled in.
// RunStage() below compares the plan with the folder's manifest, skips when up to date (unless
// --force), removes the old manifest before executing (so an interrupted run is never taken as
// complete) and writes the new manifest last.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/config/options.h"
#include "pipeline/io/manifest.h"

namespace recon {

struct StageContext {
  const JobSpec* job = nullptr;
  const SessionSpec* session = nullptr;
  std::string session_dir;  // <workspace>/<session>
  std::string stage_dir;    // <session_dir>/<folder>
  int threads = 1;          // resolved OpenMP thread budget (>= 1)
  bool force = false;
  bool quiet = false;       // no progress lines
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
  std::string summary;                     // one line
  Manifest manifest;                       // outputs, counts, timings (written by RunStage)
  std::vector<ItemFailure> failures;
  double wall_s = 0;
};

struct StageDef {
  std::string name;       // "extract_frames"
  std::string folder;     // "10_frames"
  std::string binary;     // "recon-extract-frames"
  std::string producer;   // producer version: rgbd-recon version + artifact schema of this stage
  std::string summary;    // one line for --help and `recon status`
  std::vector<std::string> upstream;  // stages whose folders it reads
  // Command-line shorthands of option keys, e.g. {"--poses", "stages.fuse_map.poses", help}: on the
  // stage's executable and on `recon run` / `recon status`, `--poses X` is `--set key=X`.
  struct CliAlias {
    std::string flag, key, help;
  };
  std::vector<CliAlias> cli_aliases;
  std::function<StagePlan(const StageContext&)> plan;
  std::function<StageReport(const StageContext&, const StagePlan&)> execute;
  // Binds and checks the options (throws ConfigError); returns their resolved YAML (a map).
  std::function<void(const JobSpec&, YAML::Emitter*)> resolve;
  // Every option key (relative to stages.<name>) with type, default, unit, meaning.
  std::function<std::vector<OptionRow>()> list_options;
};

// The options of stage `stage` from the job: its section bound with ReadOptions, then Check().
template <class O>
O StageOptionsFromJob(const JobSpec& job, const std::string& stage) {
  O o;
  ReadOptions(job.StageNode(stage), "stages." + stage, job.file, &o);
  o.Check();
  return o;
}
// Fills def->resolve and def->list_options from an options type and its from-job function.
template <class O>
void BindStageOptions(StageDef* def, O (*from_job)(const JobSpec&)) {
  def->resolve = [from_job](const JobSpec& job, YAML::Emitter* e) {
    O o = from_job(job);
    EmitOptions(e, o);
  };
  def->list_options = [] {
    O defaults;  // default member initialisers (not O{}: GCC 12 warns on aggregates with a base)
    return ListOptions("", defaults);
  };
}
// Marks the report failed (and says so in its summary) when failed / total > max_fraction.
void FailAboveFraction(int64_t failed, int64_t total, double max_fraction, const std::string& what, StageReport* report);

// Plan, compare with the manifest, execute if needed, write the manifest. Throws ReconError on a
// bad job or input that stops the whole stage; per-item problems are in report.failures.
StageReport RunStage(const StageDef& def, const StageContext& ctx);
FreshnessReport StageFreshness(const StageDef& def, const StageContext& ctx);

// Digest of the stage's config: name, producer, resolved options YAML, and the session's
// resolved spec text (so a changed path or camera reruns everything downstream).
std::string ConfigHash(const std::string& stage, const std::string& options_yaml, const SessionSpec& session);

// Digest of an upstream stage folder (its manifest's digest); throws InputError naming the folder
// and what to run when it is missing or corrupt.
std::string UpstreamDigest(const StageContext& ctx, const std::string& folder, const std::string& producing_stage);

// body(i) for every i in [0, n) on the OpenMP threads (dynamic schedule, one item at a time), so
// body must write its result to item i's own slot. An exception thrown by an item does not stop
// the others; after the loop the first one in item order is rethrown as InputError(error_path,
// its message). The per-frame / per-pair loops of the stages.
void ParallelForEach(int n, const std::function<void(int)>& body, const std::string& error_path);

// Throttled progress line ("[stage] 120/184 frames  45.1/s  ETA 1.8 s") on stderr; thread safe.
class Progress {
 public:
  Progress(std::string label, int64_t total, std::string unit, bool quiet);
  void Tick(int64_t n = 1);
  void Done();

 private:
  std::string label_, unit_;
  int64_t total_, done_ = 0;
  bool quiet_;
  std::mutex mu_;
  std::chrono::steady_clock::time_point start_, last_;
};

double SecondsSince(std::chrono::steady_clock::time_point t0);
void LogHeading(const std::string& text);  // "==== text ====" on stderr
void LogInfo(const std::string& text);

}  // namespace recon
