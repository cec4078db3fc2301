#include "stages/refine_bundle/refine_bundle.h"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/core/memory_budget.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/correspondence/seeding.h"
#include "pipeline/eval/evaluation_artifacts.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/optim/bundle_adjustment_memory.h"
#include "pipeline/optim/g2o.h"
#include "pipeline/optim/graph_consistency.h"
#include "pipeline/stage/parallel.h"
#include "stages/align_pairs/align_pairs_options.h"
#include "stages/cache_features/cache_features_options.h"
#include "stages/extract_frames/laser_frame_files.h"
#include "stages/filter_correspondences/filter_correspondences_options.h"
#include "stages/refine_bundle/refine_steps.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kRefineBundle;

// Loop verification uses the job's matching / filter chain and alignment options: they are part
// of this stage's configuration.
// The laser sections only for laser sessions (RGB-D hashes do not depend on them).
std::string ResolvedYaml(const JobSpec& job, bool laser_session) {
  const RefineBundleOptions o = RefineBundleOptionsFromJob(job);
  return (laser_session ? OptionsToYaml(o) : OptionsToYamlWithout(o, "laser")) + "\n--- filter_correspondences\n" +
         OptionsToYaml(FilterCorrespondencesOptionsFromJob(job)) + "\n--- align_pairs\n" +
         AlignPairsHashYaml(AlignPairsOptionsFromJob(job), laser_session) + "\nseed=" + std::to_string(job.job.seed);
}

StagePlan Plan(const StageContext& ctx) {
  StagePlan p;
  p.config_hash =
      ConfigHash(Identity(kStage).name, ResolvedYaml(*ctx.job, IsLaserSource(ctx.session->source)), *ctx.session);
  return p;
}

std::vector<StampedPose> ToTrajectory(const FrameIndex& index, const std::vector<int>& frames,
                                      const std::vector<Rigid3d>& poses) {
  std::vector<StampedPose> t;
  for (int f : frames) t.push_back({index.frames[f].timestamp_ns * 1e-9, poses[f]});
  return t;
}

}  // namespace

std::vector<std::optional<Rigid3d>> PosesByFrame(const FrameIndex& index, const std::vector<StampedPose>& traj,
                                                 double tolerance_s, const std::string& path) {
  std::vector<std::optional<Rigid3d>> out(index.frames.size());
  std::vector<std::pair<double, size_t>> order;
  for (size_t k = 0; k < traj.size(); ++k) order.push_back({traj[k].timestamp_s, k});
  std::sort(order.begin(), order.end());
  std::vector<double> stamps;
  for (const auto& [t, k] : order) stamps.push_back(t);
  for (const FrameEntry* e : index.OkFrames())
    if (const std::optional<size_t> m = NearestStamp(stamps, e->timestamp_ns * 1e-9, tolerance_s))
      out[e->id] = traj[order[*m].second].world_from_cam;
  if (traj.empty()) throw InputError(path, "empty trajectory");
  return out;
}

InitialPoses InitialPosesFromOdometry(const FrameIndex& index, const std::vector<StampedPose>& odometry,
                                      const std::string& path) {
  const std::vector<std::optional<Rigid3d>> odo_pose = PosesByFrame(index, odometry, 5e-4, path);
  const size_t n_ids = index.frames.size();
  InitialPoses p;
  p.world_from_cam.resize(n_ids);
  for (size_t f = 0; f < n_ids; ++f)
    if (odo_pose[f]) p.world_from_cam[f] = *odo_pose[f], p.frames.push_back(static_cast<int>(f));
  if (p.frames.size() < 2) throw InputError(path, "fewer than two frames with an odometry pose");
  p.position.assign(n_ids, -1);
  for (size_t k = 0; k < p.frames.size(); ++k) p.position[p.frames[k]] = static_cast<int>(k);
  return p;
}

RefineGraph GraphFromPairwise(const std::vector<PairEdge>& pairwise, const std::vector<int>& position,
                              WindowEdges window) {
  RefineGraph graph;
  const size_t n_ids = position.size();
  for (const PairEdge& e : pairwise) {
    if (!e.ok || e.pair.i >= n_ids || e.pair.j >= n_ids || position[e.pair.i] < 0 || position[e.pair.j] < 0) continue;
    PoseGraphEdge g;
    g.i = e.pair.i;
    g.j = e.pair.j;
    g.j_from_i = e.j_from_i;
    g.information = e.information;
    const bool consecutive = position[e.pair.j] - position[e.pair.i] == 1;
    g.kind = consecutive || window == WindowEdges::kTrusted ? PoseGraphEdge::kOdometry : PoseGraphEdge::kLoop;
    (consecutive ? graph.odometry_edges : graph.window_edges)++;
    graph.edges.push_back(g);
    graph.source.push_back(&e);
  }
  return graph;
}

FeatureSet FeatureReader::operator()(frame_id_t id) const {
  FeatureSet fs = ReadFeatureFile(JoinPath(feat_dir, FeatureFileName(id))).features;
  if (timing) timing->Apply(id, &fs);
  return fs;
}

std::vector<LoopOutcome> VerifyLoopCandidates(const std::vector<LoopCandidate>& candidates, const Keyframes& kf,
                                              const KeyframeSource& src, const LoopVerificationOptions& options,
                                              uint64_t job_seed, const std::string& progress_label, bool quiet) {
  // Queries per chunk: their candidates mostly share earlier places, so few frames are prepared twice.
  constexpr int kChunkQueries = 128;
  const int nc = static_cast<int>(candidates.size());
  std::vector<LoopOutcome> loops(nc);
  for (int c = 0; c < nc; ++c) {
    loops[c].candidate = candidates[c];
    loops[c].pair = {static_cast<frame_id_t>(kf.ids[candidates[c].candidate]),
                     static_cast<frame_id_t>(kf.ids[candidates[c].query])};
  }
  Progress progress(progress_label, nc, "pairs", quiet);
  for (int begin = 0; begin < nc;) {
    int end = begin, queries = 0;
    for (; end < nc && (queries < kChunkQueries || candidates[end].query == candidates[end - 1].query); ++end)
      queries += end == begin || candidates[end].query != candidates[end - 1].query;
    std::vector<FramePair> pairs;
    std::vector<const FrameEntry*> frames;
    std::set<frame_id_t> seen;
    for (int c = begin; c < end; ++c) {
      pairs.push_back(loops[c].pair);
      for (frame_id_t id : {loops[c].pair.i, loops[c].pair.j})
        if (seen.insert(id).second) frames.push_back(&src.index->frames[id]);
    }
    FramePreparer preparer(frames, pairs, *src.index, src.frames_dir, src.feat_dir, src.chain, src.read);
#pragma omp parallel for schedule(dynamic, 1)
    for (int c = begin; c < end; ++c) {
      LoopOutcome& L = loops[c];
      const int si = preparer.SlotOf(L.pair.i), sj = preparer.SlotOf(L.pair.j);
      const PreparedFrame* pi = preparer.Prepare(si);
      const PreparedFrame* pj = preparer.Prepare(sj);
      try {
        if (!pi || !pj) throw std::runtime_error("unreadable keyframe");  // named by ThrowFirstError below
        L.verification = VerifyPair(
            *pi, *pj, L.pair, PairSeed(job_seed, L.pair.i, L.pair.j), src.index->intrinsics, src.index->noise, options,
            [&] { return LoadPairFramesIfNeeded(src.frames_dir, *src.index, L.pair, options.alignment); });
      } catch (const std::exception& ex) {
        L.error = ex.what();
        L.over_budget = dynamic_cast<const MemoryBudgetError*>(&ex) != nullptr;
      }
      preparer.Release(si);
      preparer.Release(sj);
      progress.Tick();
    }
    preparer.ThrowFirstError();
    begin = end;
  }
  progress.Done();
  return loops;
}

void AddLoopEdges(std::vector<LoopOutcome>* loops, RefineGraph* graph) {
  for (LoopOutcome& L : *loops) {
    if (!L.verification.accepted) continue;
    PoseGraphEdge g;
    g.i = L.pair.i;
    g.j = L.pair.j;
    g.j_from_i = L.verification.edge.j_from_i;
    g.information = L.verification.edge.information;
    g.kind = PoseGraphEdge::kLoop;
    L.graph_edge = static_cast<int>(graph->edges.size());
    graph->edges.push_back(g);
    graph->source.push_back(nullptr);
  }
}

std::string FormatLoopsTsv(const std::vector<LoopOutcome>& loops, const PoseGraphResult& pg, const FrameIndex& index) {
  std::string lt =
      "# query\tcandidate\trank\tsimilarity\tmatches\tkept\tstatus\tscore\tvalid_pairs\tpenalty\tdecision\t"
      "reason\tinliers\tinlier_rmse_m\tswitch\tchi2\tactive\tref_error_m\tref_error_deg\n";
  for (const LoopOutcome& L : loops) {
    const LoopVerification& v = L.verification;
    const bool in_graph = L.graph_edge >= 0;
    const bool active = in_graph && pg.edges[L.graph_edge].active;
    lt += fmt::format("{}\t{}\t{}\t{:.4f}\t{}\t{}\t{}\t{:.4f}\t{}\t{:.4f}\t{}\t{}\t{}\t{:.4f}\t{}\t{}\t{}", L.pair.j,
                      L.pair.i, L.candidate.rank, L.candidate.similarity, v.matches, v.kept, v.status, v.score.score,
                      v.score.num_valid, v.score.penalty, v.accepted ? "accept" : "reject", v.reason, v.edge.inliers,
                      v.edge.inlier_rmse_m, in_graph ? fmt::format("{:.4f}", pg.edges[L.graph_edge].switch_value) : "-",
                      in_graph ? fmt::format("{:.3f}", pg.edges[L.graph_edge].chi2) : "-", active ? 1 : 0);
    // The loop's error against the reference poses (when both frames have one).
    const FrameEntry& ei = index.frames[L.pair.i];
    const FrameEntry& ej = index.frames[L.pair.j];
    if (v.edge.ok && ei.has_pose && ej.has_pose) {
      const Rigid3d err = (ej.world_from_cam.Inverse() * ei.world_from_cam).Inverse() * v.edge.j_from_i;
      lt += fmt::format("\t{:.4f}\t{:.3f}\n", err.translation.norm(), err.AngleRad() * 180 / M_PI);
    } else {
      lt += "\t-\t-\n";
    }
  }
  return lt;
}

namespace {

// What Execute reads once: options, folders, the frame index and the upstream manifests.
struct RefineInputs {
  RefineBundleOptions o;
  FilterCorrespondencesOptions fo;
  AlignPairsOptions ao;
  std::string frames_dir, feat_dir, corr_dir, pw_dir;
  FrameIndex index;
  Manifest feat_manifest, corr_manifest;
};

// Keypoints at their capture times (as align_pairs used them), with the odometry's motion; none
// without compensation.
std::optional<CaptureTimingCompensator> MakeCaptureTiming(const StageContext& ctx, const RefineInputs& in,
                                                          const InitialPoses& initial,
                                                          const std::vector<PairEdge>& pw_edges) {
  if (!in.ao.capture_timing.compensate) return std::nullopt;
  std::vector<const FrameEntry*> entries;
  std::vector<Rigid3d> poses;
  std::vector<bool> link_ok;
  std::set<std::pair<frame_id_t, frame_id_t>> measured;
  for (const PairEdge& e : pw_edges)
    if (e.ok) measured.insert({e.pair.i, e.pair.j});
  const std::vector<int>& frames = initial.frames;
  for (size_t p = 0; p < frames.size(); ++p) {
    entries.push_back(&in.index.frames[frames[p]]);
    poses.push_back(initial.world_from_cam[frames[p]]);
    if (p > 0) link_ok.push_back(measured.count({frame_id_t(frames[p - 1]), frame_id_t(frames[p])}) > 0);
  }
  return std::optional<CaptureTimingCompensator>(std::in_place, in.index, in.frames_dir, entries, poses, link_ok,
                                                 CacheFeaturesOptionsFromJob(*ctx.job).depth_window_px,
                                                 in.ao.capture_timing.min_delay_s);
}

Keyframes SelectKeyframes(const RefineInputs& in, const InitialPoses& initial) {
  Keyframes kf;
  kf.slot.assign(in.index.frames.size(), -1);
  for (size_t p = 0; p < initial.frames.size(); p += in.o.loops.keyframe_every)
    if (in.feat_manifest.outputs.count(FeatureFileName(initial.frames[p]))) kf.ids.push_back(initial.frames[p]);
  for (int k = 0; k < static_cast<int>(kf.ids.size()); ++k) kf.slot[kf.ids[k]] = k;
  return kf;
}

// The keyframes' bag-of-words descriptors (place_recognition.h), their feature files read three
// times (row counts, the vocabulary's training sample, the word histograms) so that no keyframe's
// descriptors stay in memory; the same vocabulary and histograms as from all descriptors at once.
// Empty when there are too few descriptors to train on.
std::vector<Eigen::VectorXf> DescribeKeyframes(const RefineInputs& in, const Keyframes& kf, const VocabularyOptions& o,
                                               uint64_t seed, StageReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  const int nk = static_cast<int>(kf.ids.size());
  auto path = [&](int k) { return JoinPath(in.feat_dir, FeatureFileName(kf.ids[k])); };
  std::vector<int64_t> offset(nk + 1, 0);
  ParallelForEach(
      nk, [&](int k) { offset[k + 1] = static_cast<int64_t>(ReadFeatureFile(path(k), false).features.size()); },
      in.feat_dir);
  for (int k = 0; k < nk; ++k) offset[k + 1] += offset[k];
  if (nk < 2 || offset[nk] < o.words) return {};
  const int64_t step = BowVocabulary::TrainingStep(offset[nk], o);
  std::vector<cv::Mat> sample(nk);
  ParallelForEach(
      nk,
      [&](int k) {
        const cv::Mat d = ReadFeatureFile(path(k)).features.descriptors;
        if (d.rows != offset[k + 1] - offset[k]) throw InputError(path(k), "descriptor rows differ from keypoints");
        for (int r = 0; r < d.rows; ++r)
          if ((offset[k] + r) % step == 0) sample[k].push_back(d.row(r));
      },
      in.feat_dir);
  cv::Mat rows;
  for (const cv::Mat& m : sample) {
    if (m.empty()) continue;
    if (!rows.empty() && (m.cols != rows.cols || m.type() != rows.type()))
      throw InputError("place_recognition", "keyframe descriptors differ in width or kind");
    rows.push_back(m);
  }
  sample.clear();
  const BowVocabulary vocab = BowVocabulary::TrainOnSample(rows, o, seed);
  report->manifest.timings_s["loop_vocabulary"] = SecondsSince(t0);
  const auto t1 = std::chrono::steady_clock::now();
  std::vector<Eigen::VectorXf> tf(nk);
  ParallelForEach(
      nk, [&](int k) { tf[k] = vocab.TermFrequencies(ReadFeatureFile(path(k)).features.descriptors); }, in.feat_dir);
  report->manifest.timings_s["loop_describe"] = SecondsSince(t1);
  return BowVocabulary::WeightTermFrequencies(std::move(tf));
}

// Candidates by bag-of-words similarity through the index (none when there are too few
// descriptors to train on); the index's work in the counts.
std::vector<LoopCandidate> RankKeyframes(const RefineInputs& in, const Keyframes& kf, const std::vector<int>& position,
                                         uint64_t seed, StageReport* report) {
  const LoopDetectionOptions& o = in.o.loops;
  const std::vector<Eigen::VectorXf> bow = DescribeKeyframes(in, kf, o.vocabulary, seed, report);
  if (bow.empty()) return {};
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> order;
  for (int id : kf.ids) order.push_back(position[id]);
  LoopRankingStats st;
  std::vector<LoopCandidate> c =
      RankLoopCandidates(bow, order, o.min_separation_frames, o.top_k, o.min_similarity, o.index, &st);
  report->manifest.timings_s["loop_index"] = SecondsSince(t0);
  auto& counts = report->manifest.counts;
  counts["loop_index_clusters"] = st.clusters;
  counts["loop_index_scored"] = st.scored;
  counts["loop_index_exhaustive"] = st.eligible;
  counts["loop_index_budget_limited"] = st.budget_limited;
  return c;
}

// The job's matching and filter chain (with the loops' RANSAC distance), S, and align_pairs' fit.
LoopVerificationOptions LoopVerificationFromJob(const RefineInputs& in) {
  LoopVerificationOptions v;
  v.pair_chain = static_cast<const PairChainOptions&>(in.fo);
  if (in.o.loops.ransac_inlier_threshold_m > 0)
    v.pair_chain.filters.ransac.inlier_threshold_m = in.o.loops.ransac_inlier_threshold_m;
  v.score = in.o.loops.score;
  v.alignment = in.ao;
  v.min_inliers = in.o.loops.min_inliers;
  v.max_inlier_rmse_m = in.o.loops.max_inlier_rmse_m;
  return v;
}

// Loop closures: keyframes, ranking, verification; accepted loops join the graph.
struct LoopSearch {
  Keyframes kf;
  std::vector<LoopOutcome> loops;
};

LoopSearch SearchLoops(const StageContext& ctx, const RefineInputs& in, const InitialPoses& initial,
                       const FeatureReader& read_features, RefineGraph* graph, StageReport* report) {
  LoopSearch ls;
  ls.kf.slot.assign(in.index.frames.size(), -1);
  if (!in.o.loops.enabled) return ls;
  const auto t_loops = std::chrono::steady_clock::now();
  ls.kf = SelectKeyframes(in, initial);
  const std::vector<LoopCandidate> cands = RankKeyframes(in, ls.kf, initial.position, ctx.job->job.seed, report);
  report->manifest.timings_s["loop_ranking"] = SecondsSince(t_loops);
  const auto t_verify = std::chrono::steady_clock::now();
  const KeyframeSource src{&in.index, in.frames_dir, in.feat_dir, in.fo.filters, read_features};
  ls.loops = VerifyLoopCandidates(cands, ls.kf, src, LoopVerificationFromJob(in), ctx.job->job.seed,
                                  Identity(kStage).name + " " + ctx.session->name + " loop candidates", ctx.quiet);
  report->manifest.timings_s["loop_verification"] = SecondsSince(t_verify);
  for (const LoopOutcome& L : ls.loops)
    if (L.over_budget) throw MemoryBudgetError(L.error);
  for (const LoopOutcome& L : ls.loops)
    if (!L.error.empty())
      throw InputError(ctx.stage_dir,
                       "loop candidate " + std::to_string(L.pair.i) + "-" + std::to_string(L.pair.j) + ": " + L.error);
  report->manifest.timings_s["loop_detection"] = SecondsSince(t_loops);
  AddLoopEdges(&ls.loops, graph);
  return ls;
}

// Every frame's keypoints for bundle adjustment.
std::vector<BaFrameObservations> CollectObservations(const RefineInputs& in, const InitialPoses& initial,
                                                     const FeatureReader& read_features) {
  std::vector<BaFrameObservations> obs(in.index.frames.size());
  ParallelForEach(
      static_cast<int>(initial.frames.size()),
      [&](int p) {
        const frame_id_t id = static_cast<frame_id_t>(initial.frames[p]);
        if (!in.feat_manifest.outputs.count(FeatureFileName(id))) return;
        const FeatureSet fs = read_features(id);
        BaFrameObservations& ob = obs[id];
        for (size_t k = 0; k < fs.size(); ++k) {
          ob.keypoints_px.push_back({fs.keypoints[k].x, fs.keypoints[k].y});
          ob.depth_m.push_back(fs.HasDepth(k) ? fs.depth_m[k] : 0.0);
        }
      },
      in.feat_dir);
  return obs;
}

// The kept matches of the active pairwise edges (from 30_correspondences) and of the active loops.
std::vector<BaMatchList> CollectMatches(const RefineInputs& in, const RefineGraph& graph, const PoseGraphResult& pg,
                                        const std::vector<LoopOutcome>& loops,
                                        const std::vector<BaFrameObservations>& obs) {
  std::vector<BaMatchList> matches;
  for (size_t g = 0; g < graph.edges.size(); ++g) {
    if (!pg.edges[g].active || !graph.source[g]) continue;
    const FramePair pr = graph.source[g]->pair;
    const std::string name = CorrFileName(pr);
    if (!in.corr_manifest.outputs.count(name)) continue;
    const PairCorrespondences c = ReadCorrFile(JoinPath(in.corr_dir, name));
    BaMatchList ml{pr.i, pr.j, {}};
    for (int k : c.Kept()) {
      const Match& m = c.matches[k];
      if (m.s < 0 || m.t < 0 || m.s >= static_cast<int>(obs[pr.i].keypoints_px.size()) ||
          m.t >= static_cast<int>(obs[pr.j].keypoints_px.size()))
        throw InputError(JoinPath(in.corr_dir, name),
                         "match index outside the frames' keypoints (rerun filter_correspondences)");
      ml.matches.push_back({static_cast<uint32_t>(m.s), static_cast<uint32_t>(m.t)});
    }
    matches.push_back(std::move(ml));
  }
  for (const LoopOutcome& L : loops) {
    if (L.graph_edge < 0 || !pg.edges[L.graph_edge].active) continue;
    BaMatchList ml{L.pair.i, L.pair.j, {}};
    for (const Match& m : L.verification.kept_matches)
      ml.matches.push_back({static_cast<uint32_t>(m.s), static_cast<uint32_t>(m.t)});
    matches.push_back(std::move(ml));
  }
  return matches;
}

// The optimised poses: the pose graph's, and bundle adjustment's where it reached the frame and
// the refinement check kept it.
struct Refined {
  PoseGraphResult pg;
  std::vector<PoseGraphEdge> edges;  // the graph's edges as solved (information calibrated when enabled)
  std::optional<InformationCalibration> calibration_before, calibration_after;
  BundleAdjustmentResult ba;
  bool ba_ran = false;
  RefinementCheck ba_check;
  std::vector<Rigid3d> final_poses;
  std::string ceres_report;
};

// Class of each graph edge for the information calibration: align_pairs' fits, loop closures.
std::vector<int> EdgeClasses(const RefineGraph& graph) {
  std::vector<int> c;
  for (const PairEdge* s : graph.source) c.push_back(s ? 0 : 1);
  return c;
}
const std::vector<std::string>& EdgeClassNames() {
  static const std::vector<std::string> names = {"pairwise", "loop_closure"};
  return names;
}

// The pose graph, and with calibrate_information its information rescaled by the chi2 of the
// first solve (graph_consistency.h) and solved again.
void SolvePoseGraph(const RefineBundleOptions& o, const InitialPoses& initial, const RefineGraph& graph, Refined* r) {
  r->edges = graph.edges;
  r->pg = OptimizePoseGraph(initial.world_from_cam, r->edges, o.pose_graph);
  r->ceres_report = "# pose graph\n" + r->pg.full_report;
  if (!o.calibrate_information) return;
  const std::vector<int> classes = EdgeClasses(graph);
  r->calibration_before = CalibrateEdgeInformation(r->edges, classes, EdgeClassNames(), r->pg);
  r->edges = ScaleInformation(r->edges, classes, *r->calibration_before);
  // The calibrated solve starts where the first ended: the drift is spread already, so the switches
  // are released at once (the held-switch solve is for a start with the whole drift in it).
  PoseGraphOptions calibrated = o.pose_graph;
  calibrated.switch_warm_start = false;
  r->pg = OptimizePoseGraph(r->pg.world_from_cam, r->edges, calibrated);
  r->calibration_after = CalibrateEdgeInformation(r->edges, classes, EdgeClassNames(), r->pg);
  r->ceres_report += "\n# pose graph, information calibrated\n" + r->pg.full_report;
}

// Bundle adjustment from the pose graph, with its active edges as relative-pose priors; its poses
// replace the graph's only when the refinement check (graph_consistency.h) keeps them.
void RefineByBundleAdjustment(const RefineInputs& in, const std::vector<BaFrameObservations>& obs,
                              const std::vector<BaMatchList>& matches, Refined* r) {
  std::vector<PoseGraphEdge> priors;
  if (in.o.bundle_adjustment.pose_priors)
    for (size_t g = 0; g < r->edges.size(); ++g)
      if (r->pg.edges[g].active) priors.push_back(r->edges[g]);
  RequireMemory(BundleAdjustmentMemoryBytes(obs.size(), matches, in.o.bundle_adjustment.solver, omp_get_max_threads()),
                "bundle adjustment of " + std::to_string(obs.size()) + " frames (bundle_adjustment_memory.h)");
  r->ba = RunBundleAdjustment(in.index.intrinsics, r->pg.world_from_cam, obs, matches, in.o.bundle_adjustment.solver,
                              priors);
  r->ba_ran = true;
  // A frame BA could not reach keeps its pose-graph pose; the gauge of BA is its first optimised
  // frame, which is also fixed in the pose graph's solution, so both live in one world frame.
  std::vector<Rigid3d> refined = r->pg.world_from_cam;
  int free_frames = -1;  // the anchor is held fixed
  for (size_t f = 0; f < refined.size(); ++f)
    if (r->ba.optimised[f] && r->pg.in_main_component[f]) refined[f] = r->ba.world_from_cam[f], ++free_frames;
  r->ba_check =
      CheckRefinement(r->edges, r->pg, refined, std::max(free_frames, 0), r->ba, in.o.bundle_adjustment.keep_quantile);
  if (r->ba_check.accepted) r->final_poses = refined;
}

Refined Optimise(const RefineInputs& in, const InitialPoses& initial, const RefineGraph& graph, const LoopSearch& ls,
                 const FeatureReader& read_features, StageReport* report) {
  Refined r;
  const auto t_pg = std::chrono::steady_clock::now();
  SolvePoseGraph(in.o, initial, graph, &r);
  report->manifest.timings_s["pose_graph"] = SecondsSince(t_pg);
  r.final_poses = r.pg.world_from_cam;
  if (!in.o.bundle_adjustment.enabled) return r;
  const auto t_ba = std::chrono::steady_clock::now();
  const std::vector<BaFrameObservations> obs = CollectObservations(in, initial, read_features);
  const std::vector<BaMatchList> matches = CollectMatches(in, graph, r.pg, ls.loops, obs);
  RefineByBundleAdjustment(in, obs, matches, &r);
  r.ceres_report += "\n# bundle adjustment\n" + r.ba.full_report;
  report->manifest.timings_s["bundle_adjustment"] = SecondsSince(t_ba);
  return r;
}

// refinement.yaml: the information calibration (chi2 per dof before and after) and the BA check.
std::string FormatRefinementYaml(const Refined& r) {
  std::string y = "# refine_bundle's consistency figures (pipeline/optim/graph_consistency.h): no ground truth used\n";
  auto put_cal = [&](const char* key, const std::optional<InformationCalibration>& c) {
    if (!c) return;
    y += fmt::format("{}:\n  residual_dof: {:.0f}\n", key, c->residual_dof);
    for (const EdgeClassCalibration& k : c->classes)
      y += fmt::format(
          "  {}: {{edges: {}, chi2: {:.3f}, dof: {:.3f}, chi2_per_dof: {:.4f}, scale: {:.6g}, calibrated: {}}}\n",
          k.name, k.edges, k.chi2, k.dof, k.ChiPerDof(), k.scale, k.calibrated);
  };
  y += fmt::format("information_calibration: {}\n", r.calibration_before ? "enabled" : "disabled");
  put_cal("before_calibration", r.calibration_before);
  put_cal("after_calibration", r.calibration_after);
  if (r.ba_ran) {
    const RefinementCheck& c = r.ba_check;
    y += fmt::format(
        "bundle_adjustment:\n  kept: {}\n  pose_priors: {}\n  edge_chi2_pose_graph: {:.3f}\n  edge_chi2_refined: "
        "{:.3f}\n  chi2_increase_bound: {:.3f}\n  free_frames: {}\n  edge_chi2_bound: {:.3f}\n  edges_beyond_bound: "
        "{}\n  "
        "largest_increase_edge: {{i: {}, j: {}, chi2_pose_graph: {:.3f}, chi2_refined: {:.3f}}}\n  "
        "reprojection_rmse_before_px: {:.4f}\n  "
        "reprojection_rmse_after_px: {:.4f}\n  observation_cost_before: {:.4f}\n  observation_cost_after: {:.4f}\n  "
        "reason: \"{}\"\n",
        c.accepted, r.ba.num_pose_priors, c.edge_chi2_graph, c.edge_chi2_refined, c.bound, c.free_frames, c.edge_bound,
        c.edges_beyond, c.worst_edge_i, c.worst_edge_j, c.worst_edge_chi2_graph, c.worst_edge_chi2_refined,
        c.reprojection_before_px, c.reprojection_after_px, c.observation_cost_before, c.observation_cost_after,
        c.reason);
  }
  return y;
}

// trajectory.tum, trajectory_pose_graph.tum, graph.g2o, ceres_report.txt, loops.tsv, frames.tsv,
// and the counts and summary.
void WriteRefined(const StageContext& ctx, const RefineInputs& in, const InitialPoses& initial,
                  const RefineGraph& graph, const LoopSearch& ls, const Refined& r, StageReport* report) {
  const std::vector<int>& frames = initial.frames;
  const std::vector<bool>& in_component = r.pg.in_main_component;
  std::vector<std::string> disconnected;
  for (int f : frames)
    if (!in_component[f]) disconnected.push_back(std::to_string(f));
  std::string header = "refined trajectory of session " + ctx.session->name +
                       ": camera-to-world, world = first frame's camera; pose graph" +
                       (r.ba_ran ? " + bundle adjustment" : "");
  if (!disconnected.empty()) {
    header += "\noutside the optimised component (odometry pose kept): frames";
    for (const auto& d : disconnected) header += " " + d;
  }
  auto put = [&](const std::string& name, const std::string& text) {
    WriteFileAtomic(JoinPath(ctx.stage_dir, name), text);
    report->manifest.outputs[name] = Sha256Hex(text);
  };
  put("trajectory.tum", FormatTumTrajectory(ToTrajectory(in.index, frames, r.final_poses), header));
  put("trajectory_pose_graph.tum", FormatTumTrajectory(ToTrajectory(in.index, frames, r.pg.world_from_cam),
                                                       "pose graph only, session " + ctx.session->name));
  // Loops as solved (switched-off ones left out, switch weights applied): a re-solve agrees.
  const std::vector<PoseGraphEdge> solved = EdgesAsSolved(r.edges, r.pg.edges);
  put("graph.g2o", FormatG2o(r.final_poses, solved, static_cast<frame_id_t>(frames.front())));
  put("graph_ceres.g2o", FormatG2o(r.final_poses, solved, 0, {.header_and_loop_marks = false, .fix = false}));
  put("ceres_report.txt", r.ceres_report);
  put("loops.tsv", FormatLoopsTsv(ls.loops, r.pg, in.index));
  put("refinement.yaml", FormatRefinementYaml(r));
  std::string ft = "# frame\ttimestamp_s\tin_optimised_component\tba_optimised\n";
  for (int f : frames)
    ft += fmt::format("{}\t{:.6f}\t{}\t{}\n", f, in.index.frames[f].timestamp_ns * 1e-9, in_component[f] ? 1 : 0,
                      r.ba_ran && r.ba.optimised[f] ? 1 : 0);
  put("frames.tsv", ft);

  int64_t accepted = 0, active_loops = 0, inactive_window = 0;
  for (const LoopOutcome& L : ls.loops) {
    accepted += L.verification.accepted;
    active_loops += L.graph_edge >= 0 && r.pg.edges[L.graph_edge].active;
  }
  for (size_t g = 0; g < graph.edges.size(); ++g)
    if (graph.source[g] && graph.edges[g].kind == PoseGraphEdge::kLoop && !r.pg.edges[g].active) ++inactive_window;
  auto& counts = report->manifest.counts;
  counts["frames"] = static_cast<int64_t>(frames.size());
  counts["frames_disconnected"] = static_cast<int64_t>(disconnected.size());
  counts["odometry_edges"] = graph.odometry_edges;
  counts["window_edges"] = graph.window_edges;
  counts["window_edges_inactive"] = inactive_window;
  counts["keyframes"] = static_cast<int64_t>(ls.kf.ids.size());
  counts["loop_candidates"] = static_cast<int64_t>(ls.loops.size());
  counts["loops_accepted"] = accepted;
  counts["loops_active"] = active_loops;
  if (r.ba_ran) {
    counts["ba_landmarks"] = r.ba.num_landmarks;
    counts["ba_observations"] = r.ba.num_observations;
  }
  std::string& sum = report->summary;
  sum = fmt::format(
      "{} frames, {} odometry + {} window edges ({} switched off), {} loop candidates, {} accepted, {} active",
      frames.size(), graph.odometry_edges, graph.window_edges, inactive_window, ls.loops.size(), accepted,
      active_loops);
  if (!disconnected.empty()) sum += fmt::format(", {} frames disconnected", disconnected.size());
  if (r.ba_ran)
    sum += fmt::format("; BA {} landmarks, reprojection {:.2f} -> {:.2f} px, {}", r.ba.num_landmarks,
                       r.ba_check.reprojection_before_px, r.ba_check.reprojection_after_px,
                       r.ba_check.accepted ? "kept" : "rejected (pose graph kept)");
  if (r.calibration_after)
    for (size_t k = 0; k < r.calibration_before->classes.size(); ++k) {
      const EdgeClassCalibration& c = r.calibration_before->classes[k];
      if (c.calibrated)
        sum += fmt::format("; {} chi2/dof {:.2f} -> {:.2f}", c.name, c.ChiPerDof(),
                           r.calibration_after->classes[k].ChiPerDof());
    }
}

// Odometry, pose graph and final trajectories against the reference poses (when listed).
void Evaluate(const StageContext& ctx, const RefineInputs& in, const InitialPoses& initial, const Refined& r,
              StageReport* report) {
  const std::vector<int>& frames = initial.frames;
  const EvaluationOutcome ev = WriteEvaluationArtifacts(
      ctx.stage_dir, ReadListedReference(in.frames_dir),
      {{"odometry", "odometry", ToTrajectory(in.index, frames, initial.world_from_cam)},
       {"pose_graph", "pose graph", ToTrajectory(in.index, frames, r.pg.world_from_cam)},
       {"final", std::string("final (") + (r.ba_ran && r.ba_check.accepted ? "pose graph + BA" : "pose graph") + ")",
        ToTrajectory(in.index, frames, r.final_poses)}},
      in.o.evaluation, &report->manifest.outputs);
  if (ev.evaluated)
    report->summary += fmt::format("; ATE RMSE odometry {:.2f} cm, pose graph {:.2f} cm, final {:.2f} cm",
                                   ev.evaluations[0].ate.trans_m.rmse * 100, ev.evaluations[1].ate.trans_m.rmse * 100,
                                   ev.evaluations[2].ate.trans_m.rmse * 100);
  else if (!ev.failure.empty())
    report->summary += "; no evaluation (" + ev.failure + ")";
}

// refine_bundle for a laser session (RefineLaserOptions): metascan and/or global relaxation over
// the scans' clouds from align_pairs' odometry; with neither, the pose graph of align_pairs' ICP
// edges; place-recognition loops (laser.loops) before either. No bundle adjustment (pinhole
// reprojection); 50_refined/laser.yaml says which method ran.
StageReport ExecuteLaser(const StageContext& ctx) {
  const RefineBundleOptions o = RefineBundleOptionsFromJob(*ctx.job);
  const RefineLaserOptions& lo = o.laser;
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const std::string pw_dir = ctx.DirOf(StageId::kAlignPairs);
  const FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  const Manifest pw_manifest = ReadManifest(pw_dir);
  for (const char* f : {"edges.bin", "trajectory.tum"})
    if (!pw_manifest.outputs.count(f))
      throw InputError(JoinPath(pw_dir, "manifest.yaml"), std::string("does not list ") + f + " (rerun align_pairs)");
  const std::string odo_path = JoinPath(pw_dir, "trajectory.tum");
  const InitialPoses initial = InitialPosesFromOdometry(index, ReadTumTrajectory(odo_path), odo_path);
  const auto t0 = std::chrono::steady_clock::now();
  StageReport report;
  std::vector<Rigid3d> refined = initial.world_from_cam;  // by frame id
  std::vector<PoseGraphEdge> edges;                       // frame ids
  std::string method, ceres;
  int64_t odometry_edges = 0, window_edges = 0;
  const std::vector<PairEdge> pw_edges = ReadEdgeFile(JoinPath(pw_dir, "edges.bin"));
  RefineGraph graph = GraphFromPairwise(pw_edges, initial.position, o.window_edges);
  // Place-recognition loops join align_pairs' graph; with relaxation or metascan, that graph's
  // solution is their start (refine_bundle.h).
  std::vector<LaserLoop> loops;
  std::vector<PoseGraphEdge> loop_edges;
  if (lo.loops.enabled) {
    const auto t_loops = std::chrono::steady_clock::now();
    loops = FindLaserLoops(frames_dir, index, initial.frames, ctx.session->name, lo.loops, lo.metascan_icp,
                           lo.relaxation.icp, lo.voxel_size_m, ctx.job->job.seed);
    // Solved as trusted edges, as the relaxation trusts its ICP pairs: the odometry's ICP information
    // is as confident as the loops', and the loop-outlier switches would turn off every loop that
    // disagrees with a drifted chain. graph.g2o still marks them as loops.
    for (const LaserLoop& L : loops)
      if (L.accepted) loop_edges.push_back(L.edge), loop_edges.back().kind = PoseGraphEdge::kOdometry;
    report.manifest.timings_s["loop_detection"] = SecondsSince(t_loops);
  }
  graph.edges.insert(graph.edges.end(), loop_edges.begin(), loop_edges.end());
  graph.source.resize(graph.edges.size(), nullptr);
  std::vector<Rigid3d> start = initial.world_from_cam;  // by frame id
  int64_t loops_active = 0;
  if ((lo.metascan || lo.relax) && !loop_edges.empty()) {
    Refined pre;
    SolvePoseGraph(o, initial, graph, &pre);
    start = pre.pg.world_from_cam;
    for (size_t g = 0; g < graph.edges.size(); ++g) loops_active += !graph.source[g] && pre.pg.edges[g].active;
    ceres = "# the relaxation's start: align_pairs' edges and the place loops\n" + pre.ceres_report;
  }
  if (lo.metascan || lo.relax) {
    const int n = static_cast<int>(initial.frames.size());
    std::vector<RegistrationCloud> scans(n);
    std::vector<Rigid3d> odometry(n);
    ParallelForEach(
        n,
        [&](int k) {
          scans[k] =
              ReadLaserCloud(frames_dir, index, index.frames[initial.frames[k]], lo.voxel_size_m, lo.normal_radius_m);
          odometry[k] = start[initial.frames[k]];
        },
        ctx.stage_dir);
    ScanSequenceOptions so;
    so.mode = ScanSequenceMode::kMetascan;
    so.icp = lo.metascan_icp;
    so.relax = lo.relax;
    so.relaxation = lo.relaxation;
    ScanSequenceResult seq;
    if (lo.metascan) {
      seq = RegisterScanSequence(scans, odometry, so);
    } else {
      seq.relaxation = RelaxScans(scans, odometry, lo.relaxation);
      seq.world_from_scan = seq.relaxation.world_from_scan;
    }
    // world = first scan's frame, as the odometry's (its first pose is the identity).
    const Rigid3d world_from_first = odometry.front();
    for (int k = 0; k < n; ++k) refined[initial.frames[k]] = world_from_first * seq.world_from_scan[k];
    for (PoseGraphEdge e : seq.relaxation.graph_edges) {
      e.i = initial.frames[e.i];
      e.j = initial.frames[e.j];
      edges.push_back(e);
    }
    method = std::string(lo.metascan ? "metascan" : "") + (lo.metascan && lo.relax ? " + " : "") +
             (lo.relax ? "global relaxation" : "");
    ceres += "# global relaxation: " + std::to_string(seq.relaxation.rounds) + " rounds, converged " +
             (seq.relaxation.converged ? "true" : "false") + "\n";
    report.manifest.counts["relaxation_rounds"] = seq.relaxation.rounds;
    report.manifest.counts["relaxation_edges"] = static_cast<int64_t>(edges.size());
    report.manifest.counts["relaxation_pairs_tried"] = seq.relaxation.pairs_tried;
    report.manifest.counts["relaxation_icp_iterations"] = seq.relaxation.icp_iterations;
    report.summary = fmt::format("{} scans, {}", n, method);
    if (lo.relax)
      report.summary += fmt::format(" ({} pair edges of {} tried, {} rounds, {} ICP iterations{})", edges.size(),
                                    seq.relaxation.pairs_tried, seq.relaxation.rounds, seq.relaxation.icp_iterations,
                                    seq.relaxation.converged ? "" : ", not converged");
    for (const LaserLoop& L : loops)  // the relaxation's start used them
      if (L.accepted) edges.push_back(L.edge);
  } else {
    Refined pg;
    SolvePoseGraph(o, initial, graph, &pg);
    refined = pg.pg.world_from_cam;
    edges = EdgesAsSolved(pg.edges, pg.pg.edges);
    for (PoseGraphEdge& e : edges)  // the place loops (appended last, none dropped: trusted) marked as loops
      if (&e - edges.data() >= static_cast<long>(edges.size() - loop_edges.size())) e.kind = PoseGraphEdge::kLoop;
    for (size_t g = 0; g < graph.edges.size(); ++g) loops_active += !graph.source[g] && pg.pg.edges[g].active;
    odometry_edges = graph.odometry_edges;
    window_edges = graph.window_edges;
    method = "pose graph of the ICP edges";
    ceres = pg.ceres_report;
    report.summary = fmt::format("{} scans, pose graph of {} odometry + {} window ICP edges", initial.frames.size(),
                                 graph.odometry_edges, graph.window_edges);
  }
  int64_t loops_accepted = 0;
  for (const LaserLoop& L : loops) loops_accepted += L.accepted;
  if (lo.loops.enabled)
    report.summary +=
        fmt::format("; {} place loops, {} accepted by ICP, {} active", loops.size(), loops_accepted, loops_active);
  report.summary += "; no BA (laser)";
  report.manifest.timings_s["refine"] = SecondsSince(t0);
  auto put = [&](const std::string& name, const std::string& text) {
    WriteFileAtomic(JoinPath(ctx.stage_dir, name), text);
    report.manifest.outputs[name] = Sha256Hex(text);
  };
  put("trajectory.tum", FormatTumTrajectory(ToTrajectory(index, initial.frames, refined),
                                            "refined trajectory of session " + ctx.session->name +
                                                ": sensor-to-world, world = first scan; laser scans, " + method));
  put("graph.g2o", FormatG2o(refined, edges, static_cast<frame_id_t>(initial.frames.front())));
  put("ceres_report.txt", ceres);
  if (lo.loops.enabled) put("loops.tsv", FormatLaserLoopsTsv(loops, index));
  put("laser.yaml",
      fmt::format("# refine_bundle on a laser session\nmethod: {}\nedges: {}\nodometry_edges: {}\n"
                  "window_edges: {}\nloop_search: {}\nloop_candidates: {}\nloops_accepted: {}\nloops_active: {}\n"
                  "bundle_adjustment: skipped (pinhole reprojection; laser frames are not "
                  "pinhole images)\n",
                  method, edges.size(), odometry_edges, window_edges,
                  lo.loops.enabled ? "place recognition (laser.loops, loops.tsv)" : "disabled", loops.size(),
                  loops_accepted, loops_active));
  report.manifest.counts["frames"] = static_cast<int64_t>(initial.frames.size());
  report.manifest.counts["loop_candidates"] = static_cast<int64_t>(loops.size());
  report.manifest.counts["loops_accepted"] = loops_accepted;
  report.manifest.counts["loops_active"] = loops_active;
  report.manifest.counts["odometry_edges"] = odometry_edges;
  report.manifest.counts["window_edges"] = window_edges;
  const EvaluationOutcome ev =
      WriteEvaluationArtifacts(ctx.stage_dir, ReadListedReference(frames_dir),
                               {{"odometry", "odometry", ToTrajectory(index, initial.frames, initial.world_from_cam)},
                                {"final", "final (" + method + ")", ToTrajectory(index, initial.frames, refined)}},
                               o.evaluation, &report.manifest.outputs);
  if (ev.evaluated)
    report.summary += fmt::format("; ATE RMSE odometry {:.2f} cm, final {:.2f} cm",
                                  ev.evaluations[0].ate.trans_m.rmse * 100, ev.evaluations[1].ate.trans_m.rmse * 100);
  return report;
}

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  if (IsLaserSource(ctx.session->source)) return ExecuteLaser(ctx);
  RefineInputs in;
  in.o = RefineBundleOptionsFromJob(*ctx.job);
  in.fo = FilterCorrespondencesOptionsFromJob(*ctx.job);
  in.ao = AlignPairsOptionsFromJob(*ctx.job);
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const std::string feat_dir = ctx.DirOf(StageId::kCacheFeatures);
  const std::string corr_dir = ctx.DirOf(StageId::kFilterCorrespondences);
  const std::string pw_dir = ctx.DirOf(StageId::kAlignPairs);
  in.frames_dir = frames_dir, in.feat_dir = feat_dir, in.corr_dir = corr_dir, in.pw_dir = pw_dir;
  in.index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  in.feat_manifest = ReadManifest(feat_dir);
  in.corr_manifest = ReadManifest(corr_dir);
  const Manifest pw_manifest = ReadManifest(pw_dir);
  if (pw_manifest.outputs.count(kSensorEstimateName))  // the sensor model align_pairs estimated
    ApplySensorEstimate(ReadSensorEstimate(JoinPath(pw_dir, kSensorEstimateName)), &in.index.timing, &in.index.noise);
  for (const char* f : {"edges.bin", "trajectory.tum"})
    if (!pw_manifest.outputs.count(f))
      throw InputError(JoinPath(pw_dir, "manifest.yaml"), std::string("does not list ") + f + " (rerun align_pairs)");
  StageReport report;
  const auto t_all = std::chrono::steady_clock::now();

  const std::string odo_path = JoinPath(pw_dir, "trajectory.tum");
  const InitialPoses initial = InitialPosesFromOdometry(in.index, ReadTumTrajectory(odo_path), odo_path);
  const std::vector<PairEdge> pw_edges = ReadEdgeFile(JoinPath(pw_dir, "edges.bin"));
  RefineGraph graph = GraphFromPairwise(pw_edges, initial.position, in.o.window_edges);
  const std::optional<CaptureTimingCompensator> timing = MakeCaptureTiming(ctx, in, initial, pw_edges);
  const FeatureReader read_features{in.feat_dir, timing ? &*timing : nullptr};
  const LoopSearch ls = SearchLoops(ctx, in, initial, read_features, &graph, &report);
  const Refined r = Optimise(in, initial, graph, ls, read_features, &report);
  WriteRefined(ctx, in, initial, graph, ls, r, &report);
  Evaluate(ctx, in, initial, r, &report);
  report.manifest.timings_s["total"] = SecondsSince(t_all);
  return report;
}

}  // namespace

void RefineBundleOptions::Check() const {
  CheckUnder("stages.refine_bundle.loops.vocabulary.", [&] { loops.vocabulary.Check(); });
  CheckUnder("stages.refine_bundle.loops.index.", [&] { loops.index.Check(); });
  try {
    loops.score.Check();
  } catch (const ConfigError& e) {  // loop_score.h names its keys "loop_score.<field>"
    const std::string k = e.key().rfind("loop_score.", 0) == 0 ? e.key().substr(11) : e.key();
    throw ConfigError(e.message(), "stages.refine_bundle.loops.score." + k);
  }
  CheckUnder("stages.refine_bundle.", [&] { pose_graph.Check(); });
  CheckUnder("stages.refine_bundle.", [&] { bundle_adjustment.solver.Check(); });
  CheckUnder("stages.refine_bundle.laser.", [&] { laser.relaxation.Check(); });  // names "relaxation.<field>"
  laser.loops.Check();
  try {
    laser.metascan_icp.Check();
  } catch (const ConfigError& e) {  // icp.h names its keys "icp.<field>"
    throw ConfigError(e.message(), "stages.refine_bundle.laser.metascan_" + e.key());
  }
}

RefineBundleOptions RefineBundleOptionsFromJob(const JobSpec& job) {
  return StageOptionsFromJob<RefineBundleOptions>(job, StageId::kRefineBundle);
}

const StageDef& RefineBundleStage() {
  static const StageDef def = [] {
    // refined/3: graph.g2o as solved (no switched-off loops, switch weights), graph_ceres.g2o.
    // refined/4: laser clouds keep far returns' window normals; places rank by offset Scan Contexts.
    StageDef d = MakeStageDef(StageId::kRefineBundle, "refined/4",
                              "loop closures (place recognition + seed 004 score), Ceres pose graph, bundle adjustment",
                              {{StageId::kExtractFrames, "frames"},
                               {StageId::kCacheFeatures, "features"},
                               {StageId::kFilterCorrespondences, "correspondences"},
                               {StageId::kAlignPairs, "pairwise"}},
                              RefineBundleOptionsFromJob);
    d.plan = Plan;
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
