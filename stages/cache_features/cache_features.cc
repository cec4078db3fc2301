#include "stages/cache_features/cache_features.h"

#include <fmt/format.h>

#include <algorithm>
#include <opencv2/core/utility.hpp>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "stages/extract_frames/laser_frame_files.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kCacheFeatures;
constexpr const char* kSchema = "features/1";
constexpr const char* kTimingFile = "features_timing.tsv";

struct FrameOutcome {
  std::string sha;
  size_t keypoints = 0, with_depth = 0;
  double seconds = 0;
  bool reused = false;
  std::string error;  // an output that could not be written
};

void CountFeatures(const FeatureSet& f, FrameOutcome* out) {
  out->keypoints = f.size();
  for (size_t k = 0; k < f.size(); ++k) out->with_depth += f.HasDepth(k);
}

// The frame's cache entry at path when its key matches (counts only; a corrupt or older entry
// counts as absent and is recomputed).
bool ReuseCached(const std::string& path, const std::string& key, FrameOutcome* out) {
  if (!FileExists(path)) return false;
  try {
    if (ReadFeatureCacheKey(path) != key) return false;
    const FeatureFile ff = ReadFeatureFile(path, /*with_descriptors=*/false);
    FrameOutcome r;
    r.reused = true;
    r.sha = Sha256File(path);
    CountFeatures(ff.features, &r);
    *out = r;
    return true;
  } catch (const InputError&) {
    return false;
  }
}

// Detects the frame's features, attaches their depth and writes the .feat file at path.
void DetectAndWrite(const std::string& frames_dir, const FrameIndex& index, const FrameEntry& e,
                    const CacheFeaturesOptions& o, bool laser, const std::string& key, const std::string& path,
                    FrameOutcome* out) {
  const Frame frame = LoadExtractedFrame(frames_dir, index, e);
  FeatureFile ff;
  ff.cache_key = key;
  ff.frame_id = e.id;
  ff.features = DetectFeatures(frame.color, o.detector);
  if (laser) {  // a laser frame is no pinhole image: keypoints take their pixel's own point
    AttachLaserPoints(frame.depth_m, ReadLaserPoints(frames_dir, index, e), o.depth_window_px, &ff.features);
  } else {
    AttachDepth(frame.depth_m, frame.intrinsics, o.depth_window_px, &ff.features);
  }
  out->sha = WriteFeatureFile(path, ff);
  CountFeatures(ff.features, out);
}

// The items are the extracted frames with status ok, in frame index order.
std::vector<const FrameEntry*> ItemFrames(const std::string& frames_dir, const FrameIndex& index) {
  std::vector<const FrameEntry*> frames = index.OkFrames();
  if (frames.empty()) throw InputError(frames_dir, "no usable frames to detect features in");
  return frames;
}

// Detects (or takes from the cache) the frames of ctx.items: one record per frame with its .feat
// digest, its features.tsv row and its counts.
ItemBatch Compute(const StageContext& ctx, const StagePlan&) {
  const CacheFeaturesOptions o = CacheFeaturesOptionsFromJob(*ctx.job);
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  const std::vector<const FrameEntry*> frames = ItemFrames(frames_dir, index);
  // The key of each frame's cache entry: its content and everything that shapes the detection.
  const std::string options_key =
      Sha256Hex(OptionsToYaml<FeatureDetectionOptions>(o) + "\n" + CacheFeaturesStage().producer);
  const bool laser = IsLaserSource(ctx.session->source);
  ItemBatch batch;
  batch.total = static_cast<int64_t>(frames.size());
  const int64_t first = ctx.items.first,
                last = ctx.items.All() ? batch.total - 1 : std::min(ctx.items.last, batch.total - 1);
  batch.range = {first, last};
  const int n = static_cast<int>(std::max<int64_t>(0, last - first + 1));
  std::vector<FrameOutcome> out(n);
  std::vector<ItemFailure> failures(n);
  Progress progress(Identity(kStage).name + " " + ctx.session->name, n, "frames", ctx.quiet);
  const int cv_threads = cv::getNumThreads();
  cv::setNumThreads(1);  // one thread budget: parallel over frames, no nesting
  ParallelForEach(
      n,
      [&](int i) {
        const FrameEntry& e = *frames[first + i];
        const std::string path = JoinPath(ctx.stage_dir, FeatureFileName(e.id));
        const std::string key = Sha256Hex(e.content_digest + options_key + (laser ? "\nlaser points" : ""));
        const auto t0 = std::chrono::steady_clock::now();
        try {
          if (!ReuseCached(path, key, &out[i])) DetectAndWrite(frames_dir, index, e, o, laser, key, path, &out[i]);
        } catch (const InputError& err) {
          failures[i] = {static_cast<int64_t>(e.id), "unreadable_frame", err.what()};
        } catch (const std::exception& err) {
          out[i].error = err.what();
        }
        out[i].seconds = SecondsSince(t0);
        progress.Tick();
      },
      ctx.stage_dir);
  cv::setNumThreads(cv_threads);
  progress.Done();
  for (int i = 0; i < n; ++i) {
    if (!out[i].error.empty()) throw OutputError(ctx.stage_dir, "cannot write features: " + out[i].error);
    const frame_id_t id = frames[first + i]->id;
    ItemRecord r;
    r.item = first + i;
    r.failure = failures[i];
    if (r.failure.reason.empty()) {
      r.outputs[FeatureFileName(id)] = out[i].sha;
      r.rows["features.tsv"] = fmt::format("{}\t{}\t{}\n", id, out[i].keypoints, out[i].with_depth);
      r.rows[kTimingFile] = fmt::format("{}\t{:.4f}\t{}\n", id, out[i].seconds, out[i].reused ? "cache" : "computed");
      r.values["reused"] = out[i].reused;
      r.values["keypoints"] = static_cast<double>(out[i].keypoints);
      r.values["detect_seconds"] = out[i].reused ? 0.0 : out[i].seconds;
    }
    batch.records.push_back(std::move(r));
  }
  return batch;
}

// features.tsv and the manifest's counts from every frame's record.
StageReport Finish(const StageContext& ctx, const StagePlan&, const ItemBatch& batch) {
  const CacheFeaturesOptions o = CacheFeaturesOptionsFromJob(*ctx.job);
  StageReport report;
  const int64_t n = batch.total;
  std::string tsv = "# id\tkeypoints\twith_depth\n", timing = "# id\tseconds\tsource\n";
  int64_t reused = 0, total_kp = 0, zero = 0;
  double detect_s = 0;
  for (const ItemRecord& r : batch.records) {
    if (!r.failure.reason.empty()) {
      report.failures.push_back(r.failure);
      continue;
    }
    report.manifest.outputs.insert(r.outputs.begin(), r.outputs.end());
    const int64_t kp = static_cast<int64_t>(r.values.at("keypoints"));
    reused += r.values.at("reused") != 0;
    total_kp += kp;
    zero += kp == 0;
    detect_s += r.values.at("detect_seconds");
    tsv += r.rows.at("features.tsv");
    timing += r.rows.at(kTimingFile);
  }
  WriteFileAtomic(JoinPath(ctx.stage_dir, "features.tsv"), tsv);
  report.manifest.outputs["features.tsv"] = Sha256Hex(tsv);
  // Not an output: its seconds and cache/computed column change on every rerun, and outputs are part
  // of the manifest digest that makes later stages stale.
  WriteFileAtomic(JoinPath(ctx.stage_dir, kTimingFile), timing);
  report.manifest.counts["frames"] = n - static_cast<int64_t>(report.failures.size());
  // A rerun reuses what the last run computed: a run-varying figure, so with the timings (not in the digest).
  report.manifest.timings_s["frames_reused"] = static_cast<double>(reused);
  report.manifest.counts["frames_without_features"] = zero;
  report.manifest.counts["keypoints"] = total_kp;
  report.manifest.timings_s["detect_thread_seconds"] = detect_s;
  std::ostringstream s;
  const int64_t done = n - static_cast<int64_t>(report.failures.size());
  s << done << " frames (" << reused << " from cache), " << ToString(o.detector.type) << ", "
    << (done ? total_kp / done : 0) << " keypoints/frame";
  if (zero) s << ", " << zero << " frames without features";
  report.summary = s.str();
  FailAboveFraction(static_cast<int64_t>(report.failures.size()), n, o.max_failed_fraction, "frames", &report);
  if (done == 0) report.status = StageStatus::kFailed;
  return report;
}

}  // namespace

const StageDef& CacheFeaturesStage() {
  static const StageDef def = [] {
    StageDef d =
        MakeStageDef(StageId::kCacheFeatures, kSchema,
                     "per-frame keypoints, descriptors and keypoint depth (SURF ours, ORB, SIFT, AKAZE), cached",
                     {{StageId::kExtractFrames, "frames"}}, CacheFeaturesOptionsFromJob);
    d.compute_items = Compute;
    d.item_bound = [](const StageContext& ctx) -> int64_t {
      const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
      if (!FileExists(JoinPath(frames_dir, kManifestName))) return -1;
      return static_cast<int64_t>(ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName)).OkFrames().size());
    };
    d.finish_items = Finish;
    d.execute = [](const StageContext& ctx, const StagePlan& plan) { return Finish(ctx, plan, Compute(ctx, plan)); };
    return d;
  }();
  return def;
}

}  // namespace recon
