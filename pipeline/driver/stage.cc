#include "pipeline/driver/stage.h"

#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {

const char* ToString(StageStatus s) {
  switch (s) {
    case StageStatus::kOk: return "ok";
    case StageStatus::kUpToDate: return "up to date";
    case StageStatus::kFailed: return "FAILED";
  }
  return "?";
}

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
void LogHeading(const std::string& text) { std::fprintf(stderr, "==== %s ====\n", text.c_str()); }
void LogInfo(const std::string& text) { std::fprintf(stderr, "%s\n", text.c_str()); }

std::string ConfigHash(const std::string& stage, const std::string& options_yaml, const SessionSpec& s) {
  Sha256 h;
  h.Update("stage=" + stage + "\n");
  h.Update(options_yaml);
  std::ostringstream ss;
  ss.precision(17);
  ss << "\nsession=" << s.name << "\nsource=" << s.source << "\npath=" << s.path << "\ndepth_scale=" << s.depth_scale
     << "\nframes=" << s.frames.first << "," << s.frames.last << "," << s.frames.stride << "\ncamera=";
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

std::string UpstreamDigest(const StageContext& ctx, const std::string& folder, const std::string& producing_stage) {
  const std::string dir = JoinPath(ctx.session_dir, folder);
  if (!FileExists(JoinPath(dir, kManifestName)))
    throw InputError(dir, "not complete (no manifest.yaml): run stage '" + producing_stage + "' first");
  return ReadManifest(dir).digest;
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
    plan = def.plan(ctx);
  } catch (const InputError& e) {
    FreshnessReport r;
    r.state = Freshness::kMissing;
    r.reason = "inputs not ready: " + e.reason();
    return r;
  }
  return CheckFreshness(ctx.stage_dir, def.producer, plan.config_hash, plan.inputs);
}

StageReport RunStage(const StageDef& def, const StageContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  omp_set_num_threads(ctx.threads);
  const StagePlan plan = def.plan(ctx);
  if (!ctx.force) {
    const FreshnessReport f = CheckFreshness(ctx.stage_dir, def.producer, plan.config_hash, plan.inputs);
    if (f.state == Freshness::kUpToDate) {
      StageReport r;
      r.stage = def.name;
      r.session = ctx.session->name;
      r.status = StageStatus::kUpToDate;
      r.manifest = ReadManifest(ctx.stage_dir);
      r.summary = "up to date";
      r.wall_s = SecondsSince(t0);
      return r;
    }
    if (!ctx.quiet) LogInfo("[" + def.name + "] " + ctx.session->name + ": rerun (" + f.reason + ")");
  }
  MakeDirs(ctx.stage_dir);
  // From here on the folder is incomplete until the new manifest lands.
  std::remove(JoinPath(ctx.stage_dir, kManifestName).c_str());
  StageReport r = def.execute(ctx, plan);
  r.stage = def.name;
  r.session = ctx.session->name;
  r.wall_s = SecondsSince(t0);
  if (r.status != StageStatus::kFailed) {
    r.manifest.stage = def.name;
    r.manifest.producer_version = def.producer;
    r.manifest.config_hash = plan.config_hash;
    r.manifest.inputs = plan.inputs;
    r.manifest.timings_s["total"] = r.wall_s;
    r.manifest.counts["failed_items"] = static_cast<int64_t>(r.failures.size());
    WriteManifest(ctx.stage_dir, &r.manifest);
  }
  return r;
}

Progress::Progress(std::string label, int64_t total, std::string unit, bool quiet)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), quiet_(quiet),
      start_(std::chrono::steady_clock::now()), last_(start_) {}

void Progress::Tick(int64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ += n;
  const auto now = std::chrono::steady_clock::now();
  if (quiet_ || std::chrono::duration<double>(now - last_).count() < 1.0) return;
  last_ = now;
  const double el = std::chrono::duration<double>(now - start_).count();
  const double rate = done_ / std::max(el, 1e-9);
  std::fprintf(stderr, "[%s] %lld/%lld %s  %.1f/s  ETA %.1f s\n", label_.c_str(), (long long)done_, (long long)total_,
               unit_.c_str(), rate, rate > 0 ? (total_ - done_) / rate : 0.0);
}

void Progress::Done() {
  std::lock_guard<std::mutex> lock(mu_);
  if (quiet_) return;
  const double el = SecondsSince(start_);
  std::fprintf(stderr, "[%s] %lld %s in %.2f s (%.1f/s)\n", label_.c_str(), (long long)done_, unit_.c_str(), el,
               done_ / std::max(el, 1e-9));
}

void ParallelForEach(int n, const std::function<void(int)>& body, const std::string& error_path) {
  std::vector<std::string> errors(static_cast<size_t>(std::max(n, 0)));
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < n; ++i) {
    try {
      body(i);
    } catch (const std::exception& e) {
      errors[i] = e.what();
    }
  }
  for (const std::string& e : errors)
    if (!e.empty()) throw InputError(error_path, e);
}

}  // namespace recon
