#include "pipeline/stage/stage.h"

#include <omp.h>

#include <cstdio>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/io/file_util.h"
#include "pipeline/stage/interrupt.h"
#include "pipeline/stage/verify.h"

namespace recon {

const char* ToString(StageStatus s) {
  switch (s) {
    case StageStatus::kOk:
      return "ok";
    case StageStatus::kUpToDate:
      return "up to date";
    case StageStatus::kFailed:
      return "FAILED";
  }
  return "?";
}

std::string StageContext::DirOf(StageId id) const { return JoinPath(session_dir, Identity(id).folder); }

std::string ConfigHash(const std::string& stage, const std::string& options_yaml, const SessionSpec& s) {
  Sha256 h;
  h.Update("stage=" + stage + "\n");
  h.Update(options_yaml);
  std::ostringstream ss;
  ss.precision(17);
  ss << "\nsession=" << s.name << "\nsource=" << SourceName(s.source) << "\npath=" << s.path
     << "\ndepth_scale=" << s.depth_scale << "\nframes=" << s.frames.first << "," << s.frames.last << ","
     << s.frames.stride << "\ncamera=";
  if (s.camera.from_source) {
    ss << "from_source";
  } else {
    const Intrinsics& k = s.camera.intrinsics;
    ss << k.fx << "," << k.fy << "," << k.cx << "," << k.cy << "," << k.width << "," << k.height;
    for (double d : k.distortion) ss << "," << d;
  }
  ss << "\nsensor_timing=" << s.sensor_timing.colour_readout_s << "," << s.sensor_timing.depth_readout_s
     << "\nsensor_noise=" << s.sensor_noise.pixel_sigma_px << "," << s.sensor_noise.depth_sigma_coeff_per_m << ","
     << s.sensor_noise.depth_sigma_min_m;
  if (s.synthetic && !s.synthetic.IsNull()) {
    YAML::Emitter e;
    e << s.synthetic;
    ss << "\nsynthetic=" << e.c_str();
  }
  h.Update(ss.str());
  return h.HexDigest();
}

namespace {
std::string DigestOf(const StageContext& ctx, const UpstreamInput& u) {
  const std::string dir = ctx.DirOf(u.stage);
  const std::string manifest = JoinPath(dir, kManifestName);
  if (!FileExists(manifest))
    throw InputError(manifest,
                     "missing (the folder is not complete): run stage '" + Identity(u.stage).name + "' first" + u.hint);
  return ReadManifest(dir).digest;
}
}  // namespace

std::string UpstreamDigest(const StageContext& ctx, StageId upstream) {
  return DigestOf(ctx, UpstreamInput(upstream, ""));
}

StagePlan PlanStage(const StageDef& def, const StageContext& ctx) {
  StagePlan plan = def.plan(ctx);
  for (const UpstreamInput& u : def.upstream(*ctx.job)) plan.inputs[u.input] = DigestOf(ctx, u);
  return plan;
}

void FailAboveFraction(int64_t failed, int64_t total, double max_fraction, const std::string& what,
                       StageReport* report) {
  if (total > 0 && static_cast<double>(failed) / total <= max_fraction) return;
  report->status = StageStatus::kFailed;
  report->summary += "; " + std::to_string(failed) + "/" + std::to_string(total) + " " + what +
                     " failed (> max_failed_fraction " + std::to_string(max_fraction) + ")";
}

FreshnessReport StageFreshness(const StageDef& def, const StageContext& ctx) {
  StagePlan plan;
  try {
    plan = PlanStage(def, ctx);
  } catch (const InputError& e) {
    FreshnessReport r;
    r.state = Freshness::kMissing;
    r.reason = "inputs not ready: " + e.reason();
    return r;
  }
  return CheckFreshness(ctx.stage_dir, def.producer, plan.config_hash, plan.inputs);
}

StageMemoryBudget StageMemoryBudgetOf(const JobSpec& job, StageId stage) {
  const std::string& name = Identity(stage).name;
  const int mb = StageCommonOptionsFromJob(job, name).memory_budget_mb;
  if (mb <= 0) return {};
  return {MemoryBudgetFromMb(mb) / static_cast<uint64_t>(MemoryBudgetShares()), "stages." + name + ".memory_budget_mb"};
}

StageReport RunStage(const StageDef& def, const StageContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  // One session at a time: the stage's budget is the process's too (its own threads see it).
  const ScopedStageMemoryBudget budget(StageMemoryBudgetOf(*ctx.job, def.id), MemoryBudgetShares() == 1);
  omp_set_num_threads(ctx.threads);
  ThrowIfStopRequested();
  // Left by a run killed mid-write; the caller holds the session's lock, so nobody writes them now.
  if (const size_t n = RemoveTempFiles(ctx.stage_dir); n > 0 && !ctx.quiet)
    LogInfo("[" + def.name() + "] " + ctx.session->name + ": removed " + std::to_string(n) +
            " temporary files of an interrupted run");
  const StagePlan plan = PlanStage(def, ctx);
  if (!ctx.force) {
    const FreshnessReport f = CheckFreshness(ctx.stage_dir, def.producer, plan.config_hash, plan.inputs);
    if (f.state == Freshness::kUpToDate) {
      StageReport r;
      r.stage = def.name();
      r.session = ctx.session->name;
      r.status = StageStatus::kUpToDate;
      r.manifest = ReadManifest(ctx.stage_dir);
      r.summary = "up to date";
      r.wall_s = SecondsSince(t0);
      return r;
    }
    if (!ctx.quiet) LogInfo("[" + def.name() + "] " + ctx.session->name + ": rerun (" + f.reason + ")");
  }
  // The upstream files this stage is about to read are what their manifests say (verify.h).
  for (const UpstreamInput& u : def.upstream(*ctx.job))
    RequireUpstreamIntact(ctx.DirOf(u.stage), Identity(u.stage).name);
  MakeDirs(ctx.stage_dir);
  // From here on the folder is incomplete until the new manifest lands.
  std::remove(JoinPath(ctx.stage_dir, kManifestName).c_str());
  StageReport r;
  ResetLargestMemoryEstimate();
  try {
    if (def.SupportsItems()) {
      RemoveParts(ctx);  // a whole run replaces whatever chunks were there
      StageContext all = ctx;
      all.items = ItemRange();
      r = def.finish_items(all, plan, def.compute_items(all, plan));
    } else {
      r = def.execute(ctx, plan);
    }
  } catch (const MemoryBudgetError& e) {
    RemoveTempFiles(ctx.stage_dir);
    throw MemoryBudgetError("stage " + def.name() + ": " + e.what());  // the estimate was made deep in a library
  } catch (...) {
    RemoveTempFiles(ctx.stage_dir);  // interrupted or failed: nothing half-written stays behind
    throw;
  }
  if (const MemoryEstimate m = LargestMemoryEstimate(); m.bytes > 0 && !ctx.quiet)
    LogInfo("[" + def.name() + "] " + ctx.session->name + ": largest memory estimate " + FormatMegabytes(m.bytes) +
            " of the budget " + FormatMegabytes(MemoryBudgetBytes()) + ": " + m.what);
  FinishStageReport(def, ctx, plan, t0, &r);
  return r;
}

void FinishStageReport(const StageDef& def, const StageContext& ctx, const StagePlan& plan,
                       std::chrono::steady_clock::time_point t0, StageReport* r) {
  r->stage = def.name();
  r->session = ctx.session->name;
  r->wall_s = SecondsSince(t0);
  if (r->status == StageStatus::kFailed) return;
  r->manifest.stage = def.name();
  r->manifest.producer_version = def.producer;
  r->manifest.config_hash = plan.config_hash;
  r->manifest.inputs = plan.inputs;
  r->manifest.timings_s["total"] = r->wall_s;
  r->manifest.counts["failed_items"] = static_cast<int64_t>(r->failures.size());
  YAML::Emitter options;
  def.resolve(*ctx.job, &options);
  r->manifest.options_yaml = options.c_str();
  r->manifest.tools = ToolVersions();
  WriteManifest(ctx.stage_dir, &r->manifest);
}

}  // namespace recon
