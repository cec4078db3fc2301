#include "stages/filter_correspondences/filter_correspondences.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/correspondence/draw_matches.h"
#include "pipeline/correspondence/frame_preparer.h"
#include "pipeline/correspondence/pair_matcher.h"
#include "pipeline/correspondence/pair_quality.h"
#include "pipeline/correspondence/seeding.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/png_fast_write.h"
#include "stages/align_pairs/align_pairs_options.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kFilterCorrespondences;

// With align_pairs' fallback "icp" a consecutive pair whose features fail is aligned there by
// depth alone (textureless scenes: the fr3 cabinet), and align_pairs fails the session when too
// many pairs stay failed after that; here too many failed pairs are then only reported.
bool FailedPairsRescuedDownstream(const JobSpec& job) {
  return AlignPairsOptionsFromJob(job).fallback == OdometryFallback::kIcp;
}

StagePlan Plan(const StageContext& ctx) {
  StagePlan p;
  FilterCorrespondencesOptions o = FilterCorrespondencesOptionsFromJob(*ctx.job);
  p.config_hash = ConfigHash(Identity(kStage).name,
                             OptionsToYaml(o) + "\nseed=" + std::to_string(ctx.job->job.seed) +
                                 (FailedPairsRescuedDownstream(*ctx.job) ? "\nfailed pairs: align_pairs icp" : ""),
                             *ctx.session);
  return p;
}

struct PairOutcome {
  PairQuality quality;
  PairCorrespondences corr;
  FilterChainResult chain;
  MatchStats match_stats;
  double match_us = 0;
  std::string sha, picture_sha;
};

std::vector<FramePair> SelectPairs(const std::vector<frame_id_t>& ids, const PairSelectionOptions& o) {
  std::vector<FramePair> pairs;
  const int k = o.mode == PairMode::kConsecutive ? 1 : o.window;
  for (size_t a = 0; a < ids.size(); ++a)
    for (size_t b = a + 1; b <= a + static_cast<size_t>(k) && b < ids.size(); ++b) pairs.push_back({ids[a], ids[b]});
  return pairs;
}

// pictures/NNNNNN_NNNNNN.png of pair pr as in the paper's Figs. 5-7; returns "<rel path> <sha>".
std::string WritePairPicture(const std::string& stage_dir, const std::string& frames_dir, const FrameIndex& index,
                             FramePair pr, const PreparedFrame& s, const PreparedFrame& t,
                             const std::vector<Match>& matches, const std::vector<RejectReason>& reasons) {
  const Frame fs = LoadExtractedFrame(frames_dir, index, index.frames[pr.i]);
  const Frame ft = LoadExtractedFrame(frames_dir, index, index.frames[pr.j]);
  const cv::Mat pic = DrawMatchPicture(fs.color, ft.color, s.keypoints.pixels, t.keypoints.pixels, matches, reasons);
  const std::vector<uint8_t> png = EncodePngFast(pic, 1);  // io/png_fast_write.h
  const std::string name = CorrFileName(pr);
  const std::string rel = "pictures/" + name.substr(0, name.size() - 5) + ".png";
  WriteFileAtomic(JoinPath(stage_dir, rel), png.data(), png.size());
  return rel + " " + Sha256Hex(png.data(), png.size());
}

// One pair: match, filter, write its .corr file; quality against the reference poses when both
// frames have one; its picture when p is a picture index.
void ProcessPair(const StageContext& ctx, const FilterCorrespondencesOptions& o, const FrameIndex& index,
                 const std::string& frames_dir, int p, FramePair pr, const PreparedFrame& s, const PreparedFrame& t,
                 PairOutcome* r) {
  PairMatch pm = MatchPair(s, t, o, PairSeed(ctx.job->job.seed, pr.i, pr.j));
  r->match_stats = pm.match_stats;
  r->match_us = pm.match_us;
  r->chain = std::move(pm.chain);
  r->corr.pair = pr;
  r->corr.status = r->chain.status;
  r->corr.matches = std::move(pm.matches);
  r->corr.reasons = r->chain.reasons;
  r->corr.has_transform = r->chain.has_transform;
  r->corr.j_from_i = r->chain.target_from_source;
  r->sha = WriteCorrFile(JoinPath(ctx.stage_dir, CorrFileName(pr)), r->corr);
  const FrameEntry& ei = index.frames[pr.i];
  const FrameEntry& ej = index.frames[pr.j];
  if (ei.has_pose && ej.has_pose)
    r->quality = EvaluatePairQuality(s.keypoints.points, t.keypoints.points, r->corr.matches, r->chain.reasons,
                                     ej.world_from_cam.Inverse() * ei.world_from_cam, o.true_inlier_m);
  if (o.picture_every > 0 && p % o.picture_every == 0)
    r->picture_sha = WritePairPicture(ctx.stage_dir, frames_dir, index, pr, s, t, r->corr.matches, r->chain.reasons);
}

std::string StatsCsvHeader(const std::vector<std::string>& steps) {
  std::string h = "i,j,status,queries,matches";
  for (const auto& step : steps) h += ",after_" + step;
  h += ",kept,match_us";
  for (const auto& step : steps) h += "," + step + "_us";
  return h + ",filters_total_us\n";
}

// stats.csv row: counts after every step (-1 = did not run), times in whole microseconds.
std::string StatsCsvRow(FramePair pr, const PairOutcome& r) {
  std::string row =
      fmt::format("{},{},{},{},{}", pr.i, pr.j, ToString(r.chain.status), r.match_stats.queries, r.corr.matches.size());
  for (const auto& st : r.chain.steps) row += fmt::format(",{}", st.ran ? st.input - st.rejected : -1);
  row += fmt::format(",{},{}", r.chain.kept.size(), static_cast<int64_t>(r.match_us));
  for (const auto& st : r.chain.steps) row += fmt::format(",{}", static_cast<int64_t>(st.time_us));
  return row + fmt::format(",{}\n", static_cast<int64_t>(r.chain.total_time_us));
}

std::string QualityCsvHeader(const std::vector<std::string>& steps) {
  std::string h = "i,j,with_depth,true_inliers,kept_true,kept_false";
  for (const auto& step : steps) h += "," + step + "_rejected_true," + step + "_rejected_false";
  return h + "\n";
}

// quality.csv row: per step, the true and false matches it rejected (the lift step's reason is
// no_depth).
std::string QualityCsvRow(FramePair pr, const PairQuality& q, const std::vector<std::string>& steps) {
  std::string row =
      fmt::format("{},{},{},{},{},{}", pr.i, pr.j, q.with_depth, q.true_inliers, q.kept_true, q.kept_false);
  for (const auto& step : steps) {
    RejectReason rr = RejectReason::kKept;
    if (ParseRejectReason(step == "lift" ? "no_depth" : step, &rr)) {
      row += fmt::format(",{},{}", q.rejected_true[static_cast<int>(rr)], q.rejected_false[static_cast<int>(rr)]);
    } else {
      row += ",0,0";
    }
  }
  return row + "\n";
}

// A pair's quality as record values (only when evaluated), and back.
void PutQuality(const PairQuality& q, ItemRecord* r) {
  if (!q.evaluated) return;
  r->values["q.with_depth"] = q.with_depth;
  r->values["q.true_inliers"] = q.true_inliers;
  r->values["q.kept_true"] = q.kept_true;
  r->values["q.kept_false"] = q.kept_false;
  for (int k = 0; k < kNumRejectReasons; ++k) {
    r->values["q.rejected_true." + std::to_string(k)] = q.rejected_true[k];
    r->values["q.rejected_false." + std::to_string(k)] = q.rejected_false[k];
  }
}
PairQuality GetQuality(const ItemRecord& r) {
  PairQuality q;
  if (!r.values.count("q.true_inliers")) return q;
  q.evaluated = true;
  q.with_depth = static_cast<int>(r.values.at("q.with_depth"));
  q.true_inliers = static_cast<int>(r.values.at("q.true_inliers"));
  q.kept_true = static_cast<int>(r.values.at("q.kept_true"));
  q.kept_false = static_cast<int>(r.values.at("q.kept_false"));
  for (int k = 0; k < kNumRejectReasons; ++k) {
    q.rejected_true[k] = static_cast<int>(r.values.at("q.rejected_true." + std::to_string(k)));
    q.rejected_false[k] = static_cast<int>(r.values.at("q.rejected_false." + std::to_string(k)));
  }
  return q;
}

// quality.csv and its totals in the manifest, when any pair was evaluated.
QualityTotals WriteQuality(const StageContext& ctx, const std::vector<std::string>& steps, const ItemBatch& batch,
                           StageReport* report) {
  QualityTotals tot;
  std::string csv = QualityCsvHeader(steps);
  for (const ItemRecord& r : batch.records) {
    const auto row = r.rows.find("quality.csv");
    if (row == r.rows.end()) continue;
    tot.Add(GetQuality(r));
    csv += row->second;
  }
  if (tot.pairs == 0) return tot;
  WriteFileAtomic(JoinPath(ctx.stage_dir, "quality.csv"), csv);
  Manifest& m = report->manifest;
  m.outputs["quality.csv"] = Sha256Hex(csv);
  m.counts["quality_pairs"] = tot.pairs;
  m.counts["quality_true_inliers"] = tot.true_inliers;
  m.counts["quality_kept_true"] = tot.kept_true;
  m.counts["quality_kept_false"] = tot.kept_false;
  for (int k = 1; k < kNumRejectReasons; ++k) {
    if (tot.rejected_true[k] + tot.rejected_false[k] == 0) continue;
    const std::string n = ToString(static_cast<RejectReason>(k));
    m.counts["quality_" + n + "_rejected_true"] = tot.rejected_true[k];
    m.counts["quality_" + n + "_rejected_false"] = tot.rejected_false[k];
  }
  return tot;
}

// A pair's record: its .corr and picture digests, its rows of pairs.tsv, stats.csv and (when
// evaluated) quality.csv, its counts and, when its chain did not end ok, its failure.
ItemRecord PairRecord(const FilterCorrespondencesOptions& o, int64_t p, FramePair pr, const PairOutcome& r) {
  ItemRecord rec;
  rec.item = p;
  rec.outputs[CorrFileName(pr)] = r.sha;
  if (!r.picture_sha.empty()) {
    const size_t sp = r.picture_sha.find(' ');
    rec.outputs[r.picture_sha.substr(0, sp)] = r.picture_sha.substr(sp + 1);
  }
  rec.rows["pairs.tsv"] = fmt::format("{}\t{}\t{}\n", pr.i, pr.j, PairModeChoices().NameOf(o.pairs.mode));
  rec.rows["stats.csv"] = StatsCsvRow(pr, r);
  if (r.quality.evaluated) rec.rows["quality.csv"] = QualityCsvRow(pr, r.quality, o.filters.steps);
  PutQuality(r.quality, &rec);
  rec.values["kept"] = static_cast<double>(r.chain.kept.size());
  rec.values["filter_us"] = r.chain.total_time_us;
  rec.values["match_us"] = r.match_us;
  if (r.chain.status != PairStatus::kOk) {
    const std::string pair_name = std::to_string(pr.i) + "-" + std::to_string(pr.j);
    rec.failure = {p, ToString(r.chain.status),
                   "pair " + pair_name + ": " + std::to_string(r.corr.matches.size()) + " matches, " +
                       std::to_string(r.chain.kept.size()) + " kept"};
  }
  return rec;
}

struct PairTotals {
  int64_t failed = 0, kept = 0;
  double filter_us = 0, match_us = 0;
};

// pairs.tsv, stats.csv, the .corr and picture digests and the failed pairs into the report.
PairTotals WritePairTables(const StageContext& ctx, const FilterCorrespondencesOptions& o, const ItemBatch& batch,
                           StageReport* report) {
  std::string pairs_tsv = "# i\tj\treason\n", stats = StatsCsvHeader(o.filters.steps);
  PairTotals tot;
  for (const ItemRecord& r : batch.records) {
    pairs_tsv += r.rows.at("pairs.tsv");
    report->manifest.outputs.insert(r.outputs.begin(), r.outputs.end());
    stats += r.rows.at("stats.csv");
    if (!r.failure.reason.empty()) {
      ++tot.failed;
      report->failures.push_back(r.failure);
    }
    tot.kept += static_cast<int64_t>(r.values.at("kept"));
    tot.filter_us += r.values.at("filter_us");
    tot.match_us += r.values.at("match_us");
  }
  WriteFileAtomic(JoinPath(ctx.stage_dir, "pairs.tsv"), pairs_tsv);
  WriteFileAtomic(JoinPath(ctx.stage_dir, "stats.csv"), stats);
  report->manifest.outputs["pairs.tsv"] = Sha256Hex(pairs_tsv);
  report->manifest.outputs["stats.csv"] = Sha256Hex(stats);
  return tot;
}

// Laser sessions: the chain's steps that assume a pinhole image are dropped, each with its reason
// (the 3-D steps and RANSAC run on the keypoints' own points, cache_features AttachLaserPoints).
std::vector<std::pair<std::string, std::string>> DropPinholeSteps(FilterChainOptions* chain) {
  const std::vector<std::pair<std::string, std::string>> pinhole = {
      {"angle",
       "the slope of match lines in a side-by-side pinhole picture; a laser image's columns are azimuth and its "
       "rows scan lines, so matches of a moving scanner have no common slope"},
      {"curvature", "curvature from the depth image back-projected through pinhole intrinsics (nominal for laser)"}};
  std::vector<std::pair<std::string, std::string>> dropped;
  for (const auto& [step, why] : pinhole) {
    auto it = std::find(chain->steps.begin(), chain->steps.end(), step);
    if (it == chain->steps.end()) continue;
    chain->steps.erase(it);
    dropped.push_back({step, why});
  }
  return dropped;
}

// Laser sessions: align_pairs registers every pair on the scans' clouds whatever the features gave
// (from the scans' odometry or by global registration when the fit fails, align_pairs_options.h
// LaserAlignOptions) and fails the session itself when too many pairs stay unregistered; few
// feature matches here (bearing-angle images of sparse or repetitive scenes) are only reported.
void ReportLaserFailedPairs(int64_t failed, int64_t np, double max_failed_fraction, StageReport* report) {
  if (np > 0 && failed > max_failed_fraction * np)
    report->summary +=
        fmt::format("; {} of {} pairs failed: left to align_pairs' registration of the scans", failed, np);
}

// The stage's options for this session (laser: without the pinhole steps, *dropped says which).
FilterCorrespondencesOptions SessionOptions(const StageContext& ctx,
                                            std::vector<std::pair<std::string, std::string>>* dropped) {
  FilterCorrespondencesOptions o = FilterCorrespondencesOptionsFromJob(*ctx.job);
  if (IsLaserSource(ctx.session->source)) *dropped = DropPinholeSteps(&o.filters);
  return o;
}

// Matches and filters the pairs of ctx.items (the items are the selected pairs in order).
ItemBatch Compute(const StageContext& ctx, const StagePlan&) {
  std::vector<std::pair<std::string, std::string>> dropped;
  const FilterCorrespondencesOptions o = SessionOptions(ctx, &dropped);
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const std::string feat_dir = ctx.DirOf(StageId::kCacheFeatures);
  const FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  // Frames that have features (a frame the feature stage skipped has no .feat file).
  std::vector<const FrameEntry*> frames;
  for (const FrameEntry* e : index.OkFrames()) {
    if (FileExists(JoinPath(feat_dir, FeatureFileName(e->id)))) frames.push_back(e);
  }
  if (frames.size() < 2) throw InputError(feat_dir, "fewer than two frames with features: no pair to match");
  std::vector<frame_id_t> ids;
  for (const FrameEntry* e : frames) ids.push_back(e->id);
  const std::vector<FramePair> all_pairs = SelectPairs(ids, o.pairs);
  ItemBatch batch;
  batch.total = static_cast<int64_t>(all_pairs.size());
  const int64_t first = ctx.items.first;
  const int64_t last = ctx.items.All() ? batch.total - 1 : std::min(ctx.items.last, batch.total - 1);
  batch.range = {first, last};
  const int64_t lo = std::min(first, batch.total), hi = std::max(lo, last + 1);  // empty past the last pair
  const std::vector<FramePair> pairs(all_pairs.begin() + lo, all_pairs.begin() + hi);
  const int np = static_cast<int>(pairs.size());

  FramePreparer preparer(frames, pairs, index, frames_dir, feat_dir, o.filters);
  // Each pair's outcome (its matches, reasons, chain) becomes its record at once: only the pairs in
  // flight hold theirs.
  std::vector<ItemRecord> records(np);
  std::vector<std::string> errors(np);
  MakeDirs(JoinPath(ctx.stage_dir, "pictures"));
  Progress progress(Identity(kStage).name + " " + ctx.session->name, np, "pairs", ctx.quiet);
  ParallelForEach(
      np,
      [&](int p) {
        const FramePair pr = pairs[p];
        const int fi = preparer.SlotOf(pr.i), fj = preparer.SlotOf(pr.j);
        const PreparedFrame* ps = preparer.Prepare(fi);
        const PreparedFrame* pt = preparer.Prepare(fj);
        try {
          if (!ps || !pt) throw std::runtime_error("unreadable frame");  // reported with its file below
          PairOutcome out;
          ProcessPair(ctx, o, index, frames_dir, static_cast<int>(first) + p, pr, *ps, *pt, &out);
          records[p] = PairRecord(o, first + p, pr, out);
        } catch (const MemoryBudgetError&) {
          preparer.Release(fi);  // not a bad pair: the stage fails with it, exit 1 (core/memory_budget.h)
          preparer.Release(fj);
          throw;
        } catch (const std::exception& e) {
          errors[p] = e.what();
        }
        preparer.Release(fi);
        preparer.Release(fj);
        progress.Tick();
      },
      ctx.stage_dir);
  progress.Done();
  preparer.ThrowFirstError();  // an unreadable frame fails the stage, naming its file (before its pairs do)
  batch.timings_s["prepare_thread_seconds"] = preparer.ThreadSeconds();
  for (int p = 0; p < np; ++p)
    if (!errors[p].empty())
      throw InputError(ctx.stage_dir,
                       "pair " + std::to_string(pairs[p].i) + "-" + std::to_string(pairs[p].j) + ": " + errors[p]);
  batch.records = std::move(records);
  return batch;
}

// The tables, counts and summary from every pair's record.
StageReport Finish(const StageContext& ctx, const StagePlan&, const ItemBatch& batch) {
  std::vector<std::pair<std::string, std::string>> dropped;
  const FilterCorrespondencesOptions o = SessionOptions(ctx, &dropped);
  const int64_t np = batch.total;
  StageReport report;
  if (IsLaserSource(ctx.session->source)) {
    std::string tsv = "# step\treason it does not run on laser frames\n";
    for (const auto& [step, why] : dropped) tsv += step + "\t" + why + "\n";
    WriteFileAtomic(JoinPath(ctx.stage_dir, "laser_skipped_steps.tsv"), tsv);
    report.manifest.outputs["laser_skipped_steps.tsv"] = Sha256Hex(tsv);
  }
  report.manifest.timings_s = batch.timings_s;
  const PairTotals tot = WritePairTables(ctx, o, batch, &report);
  const QualityTotals q = WriteQuality(ctx, o.filters.steps, batch, &report);
  report.manifest.counts["pairs"] = np;
  report.manifest.counts["pairs_failed"] = tot.failed;
  report.manifest.counts["kept_correspondences"] = tot.kept;
  report.manifest.timings_s["matching_thread_seconds"] = tot.match_us * 1e-6;
  report.manifest.timings_s["filtering_thread_seconds"] = tot.filter_us * 1e-6;
  std::ostringstream sum;
  sum << np << " pairs, " << tot.failed << " failed, " << (np ? tot.kept / np : 0) << " kept/pair, match "
      << fmt::format("{:.2f} ms + filters {:.2f} ms per pair", np ? tot.match_us / np / 1000 : 0.0,
                     np ? tot.filter_us / np / 1000 : 0.0);
  if (q.pairs > 0)
    sum << fmt::format("; vs reference poses ({:.0f} cm): precision {:.4f}, recall {:.4f}", o.true_inlier_m * 100,
                       q.Precision(), q.Recall());
  if (!dropped.empty()) sum << "; laser frames: " << dropped.size() << " pinhole steps skipped";
  report.summary = sum.str();
  if (IsLaserSource(ctx.session->source)) {
    ReportLaserFailedPairs(tot.failed, np, o.max_failed_fraction, &report);
  } else if (!FailedPairsRescuedDownstream(*ctx.job)) {
    FailAboveFraction(tot.failed, np, o.max_failed_fraction, "pairs", &report);
  } else if (np > 0 && tot.failed > o.max_failed_fraction * np) {
    report.summary +=
        fmt::format("; {} of {} pairs failed: left to align_pairs' depth-only fallback (icp)", tot.failed, np);
  }
  return report;
}

}  // namespace

const StageDef& FilterCorrespondencesStage() {
  static const StageDef def = [] {
    StageDef d = MakeStageDef(StageId::kFilterCorrespondences, "correspondences/1",
                              "pairs, matching, angle/distance/area/curvature filters and RANSAC; counts and pictures",
                              {{StageId::kExtractFrames, "frames"}, {StageId::kCacheFeatures, "features"}},
                              FilterCorrespondencesOptionsFromJob);
    d.plan = Plan;
    d.compute_items = Compute;
    // The pairs of every extracted frame: frames without features only take pairs away.
    d.item_bound = [](const StageContext& ctx) -> int64_t {
      const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
      if (!FileExists(JoinPath(frames_dir, kManifestName))) return -1;
      std::vector<frame_id_t> ids;
      for (const FrameEntry* e : ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName)).OkFrames()) ids.push_back(e->id);
      return static_cast<int64_t>(SelectPairs(ids, FilterCorrespondencesOptionsFromJob(*ctx.job).pairs).size());
    };
    d.finish_items = Finish;
    d.execute = [](const StageContext& ctx, const StagePlan& plan) { return Finish(ctx, plan, Compute(ctx, plan)); };
    return d;
  }();
  return def;
}

}  // namespace recon
