#include "stages/filter_correspondences/filter_correspondences.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/correspondence/draw_matches.h"
#include "pipeline/correspondence/pair_matcher.h"
#include "pipeline/correspondence/seeding.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/png_fast_write.h"

namespace recon {
namespace {

constexpr const char* kStage = "filter_correspondences";

StagePlan Plan(const StageContext& ctx) {
  StagePlan p;
  FilterCorrespondencesOptions o = FilterCorrespondencesOptionsFromJob(*ctx.job);
  p.config_hash = ConfigHash(kStage, OptionsToYaml(o) + "\nseed=" + std::to_string(ctx.job->job.seed), *ctx.session);
  return p;
}

// Ground-truth check of one pair (when both frames have reference poses): a match is a true
// inlier when the true motion maps its source point within true_inlier_m of its target point.
struct PairQuality {
  bool evaluated = false;
  int with_depth = 0, true_inliers = 0, kept_true = 0, kept_false = 0;
  int rejected_true[kNumRejectReasons] = {0}, rejected_false[kNumRejectReasons] = {0};
};

struct PairOutcome {
  PairQuality quality;
  PairCorrespondences corr;
  FilterChainResult chain;
  MatchStats match_stats;
  double match_us = 0;
  std::string sha, picture_sha, error;
};

std::vector<FramePair> SelectPairs(const std::vector<frame_id_t>& ids, const PairSelectionOptions& o) {
  std::vector<FramePair> pairs;
  const int k = o.mode == "consecutive" ? 1 : o.window;
  for (size_t a = 0; a < ids.size(); ++a)
    for (size_t b = a + 1; b <= a + static_cast<size_t>(k) && b < ids.size(); ++b) pairs.push_back({ids[a], ids[b]});
  return pairs;
}

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  const FilterCorrespondencesOptions o = FilterCorrespondencesOptionsFromJob(*ctx.job);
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
  const std::vector<FramePair> pairs = SelectPairs(ids, o.pairs);
  // Per frame, once: features, lifted points (from the .feat depth), curvatures. A frame is
  // prepared when its first pair needs it and released after its last pair, so the few frames in
  // use at a time live in memory that released frames used before: on this project's VMs fresh
  // memory costs ~1 ms per prepared frame (its pages), a third of preparing it.
  StageReport report;
  const int nf = static_cast<int>(frames.size());
  std::vector<PreparedFrame> prepared(nf);
  std::vector<int> slot_of(index.frames.size() + 1, -1);
  for (int f = 0; f < nf; ++f) slot_of[frames[f]->id] = f;
  const int np = static_cast<int>(pairs.size());
  std::unique_ptr<std::atomic<int>[]> uses(new std::atomic<int>[nf]);
  for (int f = 0; f < nf; ++f) uses[f] = 0;
  for (const FramePair& pr : pairs) {
    ++uses[slot_of[pr.i]];
    ++uses[slot_of[pr.j]];
  }
  std::unique_ptr<std::once_flag[]> prepared_once(new std::once_flag[nf]);
  std::vector<std::string> prepare_error(nf);
  std::vector<double> prepare_s(nf, 0.0);
  // The prepared frame f, or null when it cannot be read (prepare_error[f] says why).
  auto prepare = [&](int f) -> const PreparedFrame* {
    std::call_once(prepared_once[f], [&] {
      const auto t0 = std::chrono::steady_clock::now();
      try {
        FeatureSet features = ReadFeatureFile(JoinPath(feat_dir, FeatureFileName(frames[f]->id))).features;
        const cv::Mat depth = ChainNeedsCurvature(o.filters) ? LoadExtractedDepth(frames_dir, *frames[f]) : cv::Mat();
        prepared[f] = PrepareFrame(std::move(features), depth, index.intrinsics, o.filters);
      } catch (const std::exception& e) {
        prepare_error[f] = e.what();
      }
      prepare_s[f] = SecondsSince(t0);
    });
    return prepare_error[f].empty() ? &prepared[f] : nullptr;
  };
  auto release = [&](int f) {
    if (--uses[f] == 0) prepared[f] = PreparedFrame();
  };

  std::vector<PairOutcome> out(np);
  MakeDirs(JoinPath(ctx.stage_dir, "pictures"));
  Progress progress(std::string(kStage) + " " + ctx.session->name, np, "pairs", ctx.quiet);
#pragma omp parallel for schedule(dynamic, 1)
  for (int p = 0; p < np; ++p) {
    PairOutcome& r = out[p];
    const FramePair pr = pairs[p];
    const int fi = slot_of[pr.i], fj = slot_of[pr.j];
    const PreparedFrame* ps = prepare(fi);
    const PreparedFrame* pt = prepare(fj);
    try {
      if (!ps || !pt) throw std::runtime_error("unreadable frame");  // reported with its file below
      const PreparedFrame& s = *ps;
      const PreparedFrame& t = *pt;
      PairMatch pm = MatchPair(s, t, o.matching, o.filters, PairSeed(ctx.job->job.seed, pr.i, pr.j));
      r.match_stats = pm.match_stats;
      r.match_us = pm.match_us;
      r.chain = std::move(pm.chain);
      const std::vector<Match>& matches = pm.matches;
      r.corr.pair = pr;
      r.corr.status = r.chain.status;
      r.corr.matches = matches;
      r.corr.reasons = r.chain.reasons;
      r.corr.has_transform = r.chain.has_transform;
      r.corr.j_from_i = r.chain.target_from_source;
      r.sha = WriteCorrFile(JoinPath(ctx.stage_dir, CorrFileName(pr)), r.corr);
      const FrameEntry& ei = index.frames[pr.i];
      const FrameEntry& ej = index.frames[pr.j];
      if (ei.has_pose && ej.has_pose) {
        const Rigid3d j_from_i = ej.world_from_cam.Inverse() * ei.world_from_cam;
        PairQuality& q = r.quality;
        q.evaluated = true;
        for (size_t k = 0; k < matches.size(); ++k) {
          const Eigen::Vector3d& a = s.keypoints.points[matches[k].s];
          const Eigen::Vector3d& b = t.keypoints.points[matches[k].t];
          if (!a.allFinite() || !b.allFinite()) continue;
          ++q.with_depth;
          const bool truth = (j_from_i * a - b).norm() <= o.true_inlier_m;
          q.true_inliers += truth;
          const RejectReason why = r.chain.reasons[k];
          if (why == RejectReason::kKept) {
            (truth ? q.kept_true : q.kept_false)++;
          } else {
            (truth ? q.rejected_true : q.rejected_false)[static_cast<int>(why)]++;
          }
        }
      }
      if (o.picture_every > 0 && p % o.picture_every == 0) {
        const Frame fs = LoadExtractedFrame(frames_dir, index, index.frames[pr.i]);
        const Frame ft = LoadExtractedFrame(frames_dir, index, index.frames[pr.j]);
        const cv::Mat pic = DrawMatchPicture(fs.color, ft.color, s.keypoints.pixels, t.keypoints.pixels, matches, r.chain.reasons);
        const std::vector<uint8_t> png = EncodePngFast(pic, 1);  // io/png_fast_write.h
        const std::string name = CorrFileName(pr);
        const std::string rel = "pictures/" + name.substr(0, name.size() - 5) + ".png";
        WriteFileAtomic(JoinPath(ctx.stage_dir, rel), png.data(), png.size());
        r.picture_sha = rel + " " + Sha256Hex(png.data(), png.size());
      }
    } catch (const std::exception& e) {
      r.error = e.what();
    }
    release(fi);
    release(fj);
    progress.Tick();
  }
  progress.Done();
  for (int f = 0; f < nf; ++f)  // an unreadable frame fails the stage, naming its file (before its pairs do)
    if (!prepare_error[f].empty()) throw InputError(feat_dir, prepare_error[f]);
  double prepare_thread_s = 0;
  for (double t : prepare_s) prepare_thread_s += t;
  report.manifest.timings_s["prepare_thread_seconds"] = prepare_thread_s;

  std::ostringstream pairs_tsv, stats;
  pairs_tsv << "# i\tj\treason\n";
  stats << "i,j,status,queries,matches";
  for (const auto& step : o.filters.steps) stats << ",after_" << step;
  stats << ",kept,match_us";
  for (const auto& step : o.filters.steps) stats << "," << step << "_us";
  stats << ",filters_total_us\n";
  int64_t failed = 0, kept_total = 0;
  double filter_us = 0, match_us = 0;
  for (int p = 0; p < np; ++p) {
    const PairOutcome& r = out[p];
    if (!r.error.empty()) throw InputError(ctx.stage_dir, "pair " + std::to_string(pairs[p].i) + "-" +
                                                              std::to_string(pairs[p].j) + ": " + r.error);
    pairs_tsv << pairs[p].i << '\t' << pairs[p].j << '\t' << (o.pairs.mode == "consecutive" ? "consecutive" : "window")
              << '\n';
    report.manifest.outputs[CorrFileName(pairs[p])] = r.sha;
    if (!r.picture_sha.empty()) {
      const size_t sp = r.picture_sha.find(' ');
      report.manifest.outputs[r.picture_sha.substr(0, sp)] = r.picture_sha.substr(sp + 1);
    }
    stats << pairs[p].i << ',' << pairs[p].j << ',' << ToString(r.chain.status) << ',' << r.match_stats.queries << ','
          << r.corr.matches.size();
    for (const auto& st : r.chain.steps) stats << ',' << (st.ran ? st.input - st.rejected : -1);
    stats << ',' << r.chain.kept.size() << ',' << static_cast<int64_t>(r.match_us);
    for (const auto& st : r.chain.steps) stats << ',' << static_cast<int64_t>(st.time_us);
    stats << ',' << static_cast<int64_t>(r.chain.total_time_us) << '\n';
    if (r.chain.status != PairStatus::kOk) {
      ++failed;
      report.failures.push_back({static_cast<int64_t>(p), ToString(r.chain.status),
                                 "pair " + std::to_string(pairs[p].i) + "-" + std::to_string(pairs[p].j) + ": " +
                                     std::to_string(r.corr.matches.size()) + " matches, " +
                                     std::to_string(r.chain.kept.size()) + " kept"});
    }
    kept_total += static_cast<int64_t>(r.chain.kept.size());
    filter_us += r.chain.total_time_us;
    match_us += r.match_us;
  }
  // Precision / recall against the reference poses (matches with depth on both sides only).
  int64_t q_pairs = 0, q_true = 0, q_kept_true = 0, q_kept_false = 0;
  int64_t rej_true[kNumRejectReasons] = {0}, rej_false[kNumRejectReasons] = {0};
  std::ostringstream qcsv;
  qcsv << "i,j,with_depth,true_inliers,kept_true,kept_false";
  for (const auto& step : o.filters.steps) qcsv << "," << step << "_rejected_true," << step << "_rejected_false";
  qcsv << "\n";
  for (int p = 0; p < np; ++p) {
    const PairQuality& q = out[p].quality;
    if (!q.evaluated) continue;
    ++q_pairs;
    q_true += q.true_inliers;
    q_kept_true += q.kept_true;
    q_kept_false += q.kept_false;
    qcsv << pairs[p].i << ',' << pairs[p].j << ',' << q.with_depth << ',' << q.true_inliers << ',' << q.kept_true << ','
         << q.kept_false;
    for (const auto& step : o.filters.steps) {
      RejectReason rr = RejectReason::kKept;
      const std::string reason_name = step == "lift" ? "no_depth" : step;
      if (ParseRejectReason(reason_name, &rr)) {
        qcsv << ',' << q.rejected_true[static_cast<int>(rr)] << ',' << q.rejected_false[static_cast<int>(rr)];
      } else {
        qcsv << ",0,0";
      }
    }
    qcsv << "\n";
    for (int k = 0; k < kNumRejectReasons; ++k) {
      rej_true[k] += q.rejected_true[k];
      rej_false[k] += q.rejected_false[k];
    }
  }
  if (q_pairs > 0) {
    WriteFileAtomic(JoinPath(ctx.stage_dir, "quality.csv"), qcsv.str());
    report.manifest.outputs["quality.csv"] = Sha256Hex(qcsv.str());
    report.manifest.counts["quality_pairs"] = q_pairs;
    report.manifest.counts["quality_true_inliers"] = q_true;
    report.manifest.counts["quality_kept_true"] = q_kept_true;
    report.manifest.counts["quality_kept_false"] = q_kept_false;
    for (int k = 1; k < kNumRejectReasons; ++k) {
      if (rej_true[k] + rej_false[k] == 0) continue;
      const std::string n = ToString(static_cast<RejectReason>(k));
      report.manifest.counts["quality_" + n + "_rejected_true"] = rej_true[k];
      report.manifest.counts["quality_" + n + "_rejected_false"] = rej_false[k];
    }
  }
  WriteFileAtomic(JoinPath(ctx.stage_dir, "pairs.tsv"), pairs_tsv.str());
  WriteFileAtomic(JoinPath(ctx.stage_dir, "stats.csv"), stats.str());
  report.manifest.outputs["pairs.tsv"] = Sha256Hex(pairs_tsv.str());
  report.manifest.outputs["stats.csv"] = Sha256Hex(stats.str());
  report.manifest.counts["pairs"] = np;
  report.manifest.counts["pairs_failed"] = failed;
  report.manifest.counts["kept_correspondences"] = kept_total;
  report.manifest.timings_s["matching_thread_seconds"] = match_us * 1e-6;
  report.manifest.timings_s["filtering_thread_seconds"] = filter_us * 1e-6;
  std::ostringstream sum;
  sum << np << " pairs, " << failed << " failed, " << (np ? kept_total / np : 0) << " kept/pair, match "
      << (np ? match_us / np / 1000 : 0) << " ms + filters " << (np ? filter_us / np / 1000 : 0) << " ms per pair";
  if (q_pairs > 0) {
    char buf[160];
    std::snprintf(buf, sizeof(buf), "; vs reference poses (%.0f cm): precision %.4f, recall %.4f", o.true_inlier_m * 100,
                  q_kept_true + q_kept_false ? double(q_kept_true) / (q_kept_true + q_kept_false) : 0.0,
                  q_true ? double(q_kept_true) / q_true : 0.0);
    sum << buf;
  }
  report.summary = sum.str();
  FailAboveFraction(failed, np, o.max_failed_fraction, "pairs", &report);
  return report;
}

}  // namespace

void FilterCorrespondencesOptions::Check() const {
  CheckUnder("stages.filter_correspondences.matching.", [&] { matching.Check(); });
  CheckUnder("stages.filter_correspondences.filters.", [&] { filters.Check(); });
}

FilterCorrespondencesOptions FilterCorrespondencesOptionsFromJob(const JobSpec& job) { return StageOptionsFromJob<FilterCorrespondencesOptions>(job, StageId::kFilterCorrespondences); }

const StageDef& FilterCorrespondencesStage() {
  static const StageDef def = [] {
    StageDef d = MakeStageDef(StageId::kFilterCorrespondences, "correspondences/1",
                              "pairs, matching, angle/distance/area/curvature filters and RANSAC; counts and pictures",
                              {{StageId::kExtractFrames, "frames"}, {StageId::kCacheFeatures, "features"}},
                              FilterCorrespondencesOptionsFromJob);
    d.plan = Plan;
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
