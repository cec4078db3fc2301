#include "stages/refine_bundle/refine_bundle.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/correspondence/pair_matcher.h"
#include "pipeline/correspondence/seeding.h"
#include "pipeline/eval/plots.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/optim/g2o.h"
#include "pipeline/registration/capture_timing.h"
#include "pipeline/registration/edge_file.h"
#include "pipeline/registration/pair_alignment.h"
#include "stages/cache_features/cache_features.h"
#include "stages/filter_correspondences/filter_correspondences.h"

namespace recon {
namespace {

constexpr const char* kStage = "refine_bundle";

// Loop verification uses the job's matching / filter chain and alignment options: they are part
// of this stage's configuration.
std::string ResolvedYaml(const JobSpec& job) {
  return OptionsToYaml(RefineBundleOptionsFromJob(job)) + "\n--- filter_correspondences\n" +
         OptionsToYaml(FilterCorrespondencesOptionsFromJob(job)) + "\n--- align_pairs\n" +
         OptionsToYaml(AlignPairsOptionsFromJob(job)) + "\nseed=" + std::to_string(job.job.seed);
}

StagePlan Plan(const StageContext& ctx) {
  StagePlan p;
  p.config_hash = ConfigHash(kStage, ResolvedYaml(*ctx.job), *ctx.session);
  return p;
}

// One verified loop candidate.
struct LoopOutcome {
  LoopCandidate candidate;
  FramePair pair;  // i = candidate (earlier), j = query
  int matches = 0, kept = 0;
  std::string status;  // filter-chain status, or "ok"
  LoopScoreResult score;
  bool accepted = false;
  std::string reason;  // why rejected / "accepted"
  PairEdge edge;
  std::vector<Match> kept_matches;  // for bundle adjustment
  int graph_edge = -1;              // index in the pose graph edges
  std::string error;
};

std::string Fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof(b), f, a);
  return b;
}

// Poses per frame id from a TUM trajectory, matched by timestamp (nearest within 0.5 ms).
std::vector<std::optional<Rigid3d>> PosesByFrame(const FrameIndex& index, const std::vector<StampedPose>& traj,
                                                 const std::string& path) {
  std::vector<std::optional<Rigid3d>> out(index.frames.size());
  std::vector<std::pair<double, size_t>> stamps;
  for (size_t k = 0; k < traj.size(); ++k) stamps.push_back({traj[k].timestamp_s, k});
  std::sort(stamps.begin(), stamps.end());
  for (const FrameEntry* e : index.OkFrames()) {
    const double t = e->timestamp_ns * 1e-9;
    auto it = std::lower_bound(stamps.begin(), stamps.end(), std::make_pair(t, size_t{0}));
    double best = 1e9;
    size_t k = 0;
    for (auto c : {it, it == stamps.begin() ? it : it - 1}) {
      if (c == stamps.end()) continue;
      if (std::abs(c->first - t) < best) best = std::abs(c->first - t), k = c->second;
    }
    if (best <= 5e-4) out[e->id] = traj[k].world_from_cam;
  }
  if (traj.empty()) throw InputError(path, "empty trajectory");
  return out;
}

std::vector<StampedPose> ToTrajectory(const FrameIndex& index, const std::vector<int>& frames,
                                      const std::vector<Rigid3d>& poses) {
  std::vector<StampedPose> t;
  for (int f : frames) t.push_back({index.frames[f].timestamp_ns * 1e-9, poses[f]});
  return t;
}

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  const RefineBundleOptions o = RefineBundleOptionsFromJob(*ctx.job);
  const FilterCorrespondencesOptions fo = FilterCorrespondencesOptionsFromJob(*ctx.job);
  const AlignPairsOptions ao = AlignPairsOptionsFromJob(*ctx.job);
  const std::string frames_dir = JoinPath(ctx.session_dir, "10_frames");
  const std::string feat_dir = JoinPath(ctx.session_dir, "20_features");
  const std::string corr_dir = JoinPath(ctx.session_dir, "30_correspondences");
  const std::string pw_dir = JoinPath(ctx.session_dir, "40_pairwise");
  const FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  const Manifest feat_manifest = ReadManifest(feat_dir);
  const Manifest corr_manifest = ReadManifest(corr_dir);
  const Manifest pw_manifest = ReadManifest(pw_dir);
  for (const char* f : {"edges.bin", "trajectory.tum"})
    if (!pw_manifest.outputs.count(f))
      throw InputError(JoinPath(pw_dir, "manifest.yaml"), std::string("does not list ") + f + " (rerun align_pairs)");
  StageReport report;
  const auto t_all = std::chrono::steady_clock::now();

  // Initial poses: the odometry.
  const std::string odo_path = JoinPath(pw_dir, "trajectory.tum");
  const std::vector<StampedPose> odometry = ReadTumTrajectory(odo_path);
  const std::vector<std::optional<Rigid3d>> odo_pose = PosesByFrame(index, odometry, odo_path);
  const size_t n_ids = index.frames.size();
  std::vector<Rigid3d> initial(n_ids);
  std::vector<int> frames;  // frame ids with an initial pose, in session order
  for (size_t f = 0; f < n_ids; ++f)
    if (odo_pose[f]) initial[f] = *odo_pose[f], frames.push_back(static_cast<int>(f));
  if (frames.size() < 2) throw InputError(odo_path, "fewer than two frames with an odometry pose");
  std::vector<int> position(n_ids, -1);  // session position of each frame id
  for (size_t p = 0; p < frames.size(); ++p) position[frames[p]] = static_cast<int>(p);

  // Pairwise edges.
  const std::vector<PairEdge> pw_edges = ReadEdgeFile(JoinPath(pw_dir, "edges.bin"));
  std::vector<PoseGraphEdge> graph;
  std::vector<const PairEdge*> graph_source;  // the pairwise edge of each graph edge (nullptr: loop)
  int64_t n_odo = 0, n_window = 0;
  for (const PairEdge& e : pw_edges) {
    if (!e.ok || e.pair.i >= n_ids || e.pair.j >= n_ids || position[e.pair.i] < 0 || position[e.pair.j] < 0) continue;
    PoseGraphEdge g;
    g.i = e.pair.i;
    g.j = e.pair.j;
    g.j_from_i = e.j_from_i;
    g.information = e.information;
    const bool consecutive = position[e.pair.j] - position[e.pair.i] == 1;
    g.kind = consecutive || o.window_edges == "trusted" ? PoseGraphEdge::kOdometry : PoseGraphEdge::kLoop;
    (consecutive ? n_odo : n_window)++;
    graph.push_back(g);
    graph_source.push_back(&e);
  }

  // Keypoints at their capture times (as align_pairs used them), with the odometry's motion.
  std::optional<CaptureTimingCompensator> timing;
  if (ao.capture_timing.compensate) {
    std::vector<const FrameEntry*> entries;
    std::vector<Rigid3d> poses;
    std::vector<bool> link_ok;
    std::set<std::pair<frame_id_t, frame_id_t>> measured;
    for (const PairEdge& e : pw_edges)
      if (e.ok) measured.insert({e.pair.i, e.pair.j});
    for (size_t p = 0; p < frames.size(); ++p) {
      entries.push_back(&index.frames[frames[p]]);
      poses.push_back(initial[frames[p]]);
      if (p > 0) link_ok.push_back(measured.count({frame_id_t(frames[p - 1]), frame_id_t(frames[p])}) > 0);
    }
    timing.emplace(index, frames_dir, entries, poses, link_ok, CacheFeaturesOptionsFromJob(*ctx.job).depth_window_px,
                   ao.capture_timing.min_delay_s);
  }
  // A frame's cached features, at their capture times.
  auto read_features = [&](frame_id_t id) {
    FeatureSet fs = ReadFeatureFile(JoinPath(feat_dir, FeatureFileName(id))).features;
    if (timing) timing->Apply(id, &fs);
    return fs;
  };

  // Loop closures.
  std::vector<LoopOutcome> loops;
  std::vector<PreparedFrame> kf;            // keyframes' features (also reused by the BA below)
  std::vector<int> kf_slot(n_ids, -1);      // frame id -> index in kf
  int64_t n_keyframes = 0;
  if (o.loops.enabled) {
    const auto t_loops = std::chrono::steady_clock::now();
    std::vector<int> keyframes;  // frame ids
    for (size_t p = 0; p < frames.size(); p += o.loops.keyframe_every)
      if (feat_manifest.outputs.count(FeatureFileName(frames[p]))) keyframes.push_back(frames[p]);
    n_keyframes = static_cast<int64_t>(keyframes.size());
    const int nk = static_cast<int>(keyframes.size());
    kf.resize(nk);
    for (int k = 0; k < nk; ++k) kf_slot[keyframes[k]] = k;
    ParallelForEach(nk, [&](int k) {
      const FrameEntry& e = index.frames[keyframes[k]];
      const cv::Mat depth = ChainNeedsCurvature(fo.filters) ? LoadExtractedDepth(frames_dir, e) : cv::Mat();
      kf[k] = PrepareFrame(read_features(e.id), depth, index.intrinsics, fo.filters);
    }, feat_dir);
    std::vector<cv::Mat> descs;
    std::vector<int> order;
    for (int k = 0; k < nk; ++k) descs.push_back(kf[k].features.descriptors), order.push_back(position[keyframes[k]]);
    std::vector<LoopCandidate> cands;
    int64_t total_desc = 0;
    for (const cv::Mat& d : descs) total_desc += d.rows;
    if (nk >= 2 && total_desc >= o.loops.vocabulary.words) {
      const BowVocabulary vocab = BowVocabulary::Train(descs, o.loops.vocabulary, ctx.job->job.seed);
      const std::vector<Eigen::VectorXf> bow = vocab.Describe(descs);
      cands = RankLoopCandidates(bow, order, o.loops.min_separation_frames, o.loops.top_k, o.loops.min_similarity);
    }
    report.manifest.timings_s["loop_ranking"] = SecondsSince(t_loops);
    FilterChainOptions loop_chain = fo.filters;
    if (o.loops.ransac_inlier_threshold_m > 0) loop_chain.ransac.inlier_threshold_m = o.loops.ransac_inlier_threshold_m;
    const int nc = static_cast<int>(cands.size());
    loops.resize(nc);
    Progress progress(std::string(kStage) + " " + ctx.session->name + " loop candidates", nc, "pairs", ctx.quiet);
#pragma omp parallel for schedule(dynamic, 1)
    for (int c = 0; c < nc; ++c) {
      LoopOutcome& L = loops[c];
      L.candidate = cands[c];
      const PreparedFrame& s = kf[cands[c].candidate];
      const PreparedFrame& t = kf[cands[c].query];
      L.pair = {static_cast<frame_id_t>(keyframes[cands[c].candidate]), static_cast<frame_id_t>(keyframes[cands[c].query])};
      try {
        const PairMatch pm = MatchPair(s, t, fo.matching, loop_chain, PairSeed(ctx.job->job.seed, L.pair.i, L.pair.j));
        L.matches = static_cast<int>(pm.matches.size());
        L.kept = static_cast<int>(pm.chain.kept.size());
        L.status = ToString(pm.chain.status);
        if (pm.chain.status != PairStatus::kOk || !pm.chain.has_transform) {
          L.reason = pm.chain.status != PairStatus::kOk ? L.status : "no_ransac_transform";
        } else {
          // S over every match with depth on both sides, under the RANSAC transform (seed 004).
          std::vector<int> all(pm.matches.size());
          for (size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k);
          std::vector<Eigen::Vector3d> src_all, dst_all;
          KeptPointPairs(s, t, pm.matches, all, &src_all, &dst_all);
          // P = query (target) points, P' = candidate (source) points, candidate_from_query.
          L.score = ScoreCandidateTransform(dst_all, src_all, pm.chain.target_from_source.Inverse(), o.loops.score);
          if (!L.score.accepted) {
            L.reason = "score_below_threshold";
          } else {
            std::vector<Eigen::Vector3d> src, dst;
            KeptPointPairs(s, t, pm.matches, pm.chain.kept, &src, &dst, &L.kept_matches);
            Frame a, b;
            PairDepth depth;
            if (ao.refine == "icp") {
              a = LoadExtractedFrame(frames_dir, index, index.frames[L.pair.i]);
              b = LoadExtractedFrame(frames_dir, index, index.frames[L.pair.j]);
              depth = {&a, &b};
            }
            L.edge = AlignCorrespondences(L.pair, src, dst, index.intrinsics, index.noise, ao, depth);
            if (!L.edge.ok) {
              L.reason = "alignment_" + L.edge.reason;
            } else if (L.edge.inliers < o.loops.min_inliers) {
              L.reason = "too_few_fit_inliers";
            } else if (L.edge.inlier_rmse_m > o.loops.max_inlier_rmse_m) {
              L.reason = "fit_rmse_too_high";
            } else {
              L.accepted = true;
              L.reason = "accepted";
            }
          }
        }
      } catch (const std::exception& ex) {
        L.error = ex.what();
      }
      progress.Tick();
    }
    progress.Done();
    for (const LoopOutcome& L : loops)
      if (!L.error.empty())
        throw InputError(ctx.stage_dir, "loop candidate " + std::to_string(L.pair.i) + "-" + std::to_string(L.pair.j) +
                                            ": " + L.error);
    report.manifest.timings_s["loop_detection"] = SecondsSince(t_loops);
    for (LoopOutcome& L : loops) {
      if (!L.accepted) continue;
      PoseGraphEdge g;
      g.i = L.pair.i;
      g.j = L.pair.j;
      g.j_from_i = L.edge.j_from_i;
      g.information = L.edge.information;
      g.kind = PoseGraphEdge::kLoop;
      L.graph_edge = static_cast<int>(graph.size());
      graph.push_back(g);
      graph_source.push_back(nullptr);
    }
  }

  // Pose graph.
  const auto t_pg = std::chrono::steady_clock::now();
  const PoseGraphResult pg = OptimizePoseGraph(initial, graph, o.pose_graph);
  report.manifest.timings_s["pose_graph"] = SecondsSince(t_pg);
  std::string ceres = "# pose graph\n" + pg.full_report;
  std::vector<Rigid3d> final_poses = pg.world_from_cam;
  std::vector<bool> in_component = pg.in_main_component;

  // Bundle adjustment over the kept matches of the active pairwise edges and loops.
  BundleAdjustmentResult ba;
  bool ba_ran = false;
  if (o.bundle_adjustment.enabled) {
    const auto t_ba = std::chrono::steady_clock::now();
    std::vector<BaFrameObservations> obs(n_ids);
    ParallelForEach(static_cast<int>(frames.size()), [&](int p) {
      const frame_id_t id = static_cast<frame_id_t>(frames[p]);
      if (!feat_manifest.outputs.count(FeatureFileName(id))) return;
      FeatureSet read;  // keyframes' features are in memory already
      const FeatureSet* fs = kf_slot[id] >= 0 ? &kf[kf_slot[id]].features : nullptr;
      if (!fs) {
        read = read_features(id);
        fs = &read;
      }
      BaFrameObservations& ob = obs[id];
      for (size_t k = 0; k < fs->size(); ++k) {
        ob.keypoints_px.push_back({fs->keypoints[k].x, fs->keypoints[k].y});
        ob.depth_m.push_back(fs->HasDepth(k) ? fs->depth_m[k] : 0.0);
      }
    }, feat_dir);
    std::vector<BaMatchList> matches;
    for (size_t g = 0; g < graph.size(); ++g) {
      if (!pg.edges[g].active || !graph_source[g]) continue;
      const FramePair pr = graph_source[g]->pair;
      const std::string name = CorrFileName(pr);
      if (!corr_manifest.outputs.count(name)) continue;
      const PairCorrespondences c = ReadCorrFile(JoinPath(corr_dir, name));
      BaMatchList ml{pr.i, pr.j, {}};
      for (int k : c.Kept()) {
        const Match& m = c.matches[k];
        if (m.s < 0 || m.t < 0 || m.s >= static_cast<int>(obs[pr.i].keypoints_px.size()) ||
            m.t >= static_cast<int>(obs[pr.j].keypoints_px.size()))
          throw InputError(JoinPath(corr_dir, name), "match index outside the frames' keypoints (rerun filter_correspondences)");
        ml.matches.push_back({static_cast<uint32_t>(m.s), static_cast<uint32_t>(m.t)});
      }
      matches.push_back(std::move(ml));
    }
    for (const LoopOutcome& L : loops) {
      if (L.graph_edge < 0 || !pg.edges[L.graph_edge].active) continue;
      BaMatchList ml{L.pair.i, L.pair.j, {}};
      for (const Match& m : L.kept_matches) ml.matches.push_back({static_cast<uint32_t>(m.s), static_cast<uint32_t>(m.t)});
      matches.push_back(std::move(ml));
    }
    ba = RunBundleAdjustment(index.intrinsics, pg.world_from_cam, obs, matches, o.bundle_adjustment.solver);
    ba_ran = true;
    // A frame BA could not reach keeps its pose-graph pose; the gauge of BA is its first optimised
    // frame, which is also fixed in the pose graph's solution, so both live in one world frame.
    for (size_t f = 0; f < n_ids; ++f)
      if (ba.optimised[f] && in_component[f]) final_poses[f] = ba.world_from_cam[f];
    ceres += "\n# bundle adjustment\n" + ba.full_report;
    report.manifest.timings_s["bundle_adjustment"] = SecondsSince(t_ba);
  }

  // Artifacts.
  std::vector<std::string> disconnected;
  for (int f : frames)
    if (!in_component[f]) disconnected.push_back(std::to_string(f));
  std::string header = "refined trajectory of session " + ctx.session->name +
                       ": camera-to-world, world = first frame's camera; pose graph" +
                       (ba_ran ? " + bundle adjustment" : "");
  if (!disconnected.empty()) {
    header += "\noutside the optimised component (odometry pose kept): frames";
    for (const auto& d : disconnected) header += " " + d;
  }
  const std::vector<StampedPose> traj_final = ToTrajectory(index, frames, final_poses);
  const std::vector<StampedPose> traj_pg = ToTrajectory(index, frames, pg.world_from_cam);
  auto put = [&](const std::string& name, const std::string& text) {
    WriteFileAtomic(JoinPath(ctx.stage_dir, name), text);
    report.manifest.outputs[name] = Sha256Hex(text);
  };
  put("trajectory.tum", FormatTumTrajectory(traj_final, header));
  put("trajectory_pose_graph.tum", FormatTumTrajectory(traj_pg, "pose graph only, session " + ctx.session->name));
  put("graph.g2o", FormatG2o(final_poses, graph, static_cast<frame_id_t>(frames.front())));
  put("ceres_report.txt", ceres);
  std::ostringstream lt;
  lt << "# query\tcandidate\trank\tsimilarity\tmatches\tkept\tstatus\tscore\tvalid_pairs\tpenalty\tdecision\t"
        "reason\tinliers\tinlier_rmse_m\tswitch\tchi2\tactive\tref_error_m\tref_error_deg\n";
  int64_t accepted = 0, active_loops = 0;
  for (const LoopOutcome& L : loops) {
    const bool in_graph = L.graph_edge >= 0;
    const bool active = in_graph && pg.edges[L.graph_edge].active;
    accepted += L.accepted;
    active_loops += active;
    lt << L.pair.j << '\t' << L.pair.i << '\t' << L.candidate.rank << '\t' << Fmt("%.4f", L.candidate.similarity) << '\t'
       << L.matches << '\t' << L.kept << '\t' << L.status << '\t' << Fmt("%.4f", L.score.score) << '\t'
       << L.score.num_valid << '\t' << Fmt("%.4f", L.score.penalty) << '\t' << (L.accepted ? "accept" : "reject")
       << '\t' << L.reason << '\t' << L.edge.inliers << '\t' << Fmt("%.4f", L.edge.inlier_rmse_m) << '\t' << (in_graph ? Fmt("%.4f", pg.edges[L.graph_edge].switch_value) : "-") << '\t'
       << (in_graph ? Fmt("%.3f", pg.edges[L.graph_edge].chi2) : "-") << '\t' << (active ? 1 : 0);
    // The loop's error against the reference poses (when both frames have one).
    const FrameEntry& ei = index.frames[L.pair.i];
    const FrameEntry& ej = index.frames[L.pair.j];
    if (L.edge.ok && ei.has_pose && ej.has_pose) {
      const Rigid3d err = (ej.world_from_cam.Inverse() * ei.world_from_cam).Inverse() * L.edge.j_from_i;
      lt << '\t' << Fmt("%.4f", err.translation.norm()) << '\t' << Fmt("%.3f", err.AngleRad() * 180 / M_PI);
    } else {
      lt << "\t-\t-";
    }
    lt << '\n';
  }
  put("loops.tsv", lt.str());
  std::ostringstream ft;
  ft << "# frame\ttimestamp_s\tin_optimised_component\tba_optimised\n";
  for (int f : frames)
    ft << f << '\t' << Fmt("%.6f", index.frames[f].timestamp_ns * 1e-9) << '\t' << (in_component[f] ? 1 : 0) << '\t'
       << (ba_ran && ba.optimised[f] ? 1 : 0) << '\n';
  put("frames.tsv", ft.str());

  int64_t inactive_window = 0;
  for (size_t g = 0; g < graph.size(); ++g)
    if (graph_source[g] && graph[g].kind == PoseGraphEdge::kLoop && !pg.edges[g].active) ++inactive_window;
  report.manifest.counts["frames"] = static_cast<int64_t>(frames.size());
  report.manifest.counts["frames_disconnected"] = static_cast<int64_t>(disconnected.size());
  report.manifest.counts["odometry_edges"] = n_odo;
  report.manifest.counts["window_edges"] = n_window;
  report.manifest.counts["window_edges_inactive"] = inactive_window;
  report.manifest.counts["keyframes"] = n_keyframes;
  report.manifest.counts["loop_candidates"] = static_cast<int64_t>(loops.size());
  report.manifest.counts["loops_accepted"] = accepted;
  report.manifest.counts["loops_active"] = active_loops;
  if (ba_ran) {
    report.manifest.counts["ba_landmarks"] = ba.num_landmarks;
    report.manifest.counts["ba_observations"] = ba.num_observations;
  }
  std::ostringstream sum;
  sum << frames.size() << " frames, " << n_odo << " odometry + " << n_window << " window edges (" << inactive_window
      << " switched off), " << loops.size() << " loop candidates, " << accepted << " accepted, " << active_loops
      << " active";
  if (!disconnected.empty()) sum << ", " << disconnected.size() << " frames disconnected";
  if (ba_ran)
    sum << "; BA " << ba.num_landmarks << " landmarks, reprojection " << Fmt("%.2f", ba.reprojection_rmse_before_px)
        << " -> " << Fmt("%.2f", ba.reprojection_rmse_after_px) << " px";

  // Evaluation against the reference poses (only when the frames manifest lists them).
  if (ReadManifest(frames_dir).outputs.count("reference.tum")) {
    const std::vector<StampedPose> gt = ReadTumTrajectory(JoinPath(frames_dir, "reference.tum"));
    try {
      const TrajectoryEvaluation ev_odo = EvaluateTrajectory(ToTrajectory(index, frames, initial), gt, o.evaluation);
      const TrajectoryEvaluation ev_pg = EvaluateTrajectory(traj_pg, gt, o.evaluation);
      const TrajectoryEvaluation ev = EvaluateTrajectory(traj_final, gt, o.evaluation);
      const std::string json = "{\"odometry\": " + TrajectoryEvaluationToJson(ev_odo) +
                               ",\n \"pose_graph\": " + TrajectoryEvaluationToJson(ev_pg) +
                               ",\n \"final\": " + TrajectoryEvaluationToJson(ev) + "}\n";
      const std::string text = "== odometry ==\n" + TrajectoryEvaluationToText(ev_odo) + "\n== pose graph ==\n" +
                               TrajectoryEvaluationToText(ev_pg) + "\n== final (" +
                               (ba_ran ? "pose graph + BA" : "pose graph") + ") ==\n" + TrajectoryEvaluationToText(ev);
      put("metrics.json", json);
      put("metrics.txt", text);
      WriteAtePlots(ev.ate, JoinPath(ctx.stage_dir, "trajectory_top.png"), JoinPath(ctx.stage_dir, "ate_error.png"));
      report.manifest.outputs["trajectory_top.png"] = Sha256File(JoinPath(ctx.stage_dir, "trajectory_top.png"));
      report.manifest.outputs["ate_error.png"] = Sha256File(JoinPath(ctx.stage_dir, "ate_error.png"));
      sum << "; ATE RMSE odometry " << Fmt("%.2f", ev_odo.ate.trans_m.rmse * 100) << " cm, pose graph "
          << Fmt("%.2f", ev_pg.ate.trans_m.rmse * 100) << " cm, final " << Fmt("%.2f", ev.ate.trans_m.rmse * 100)
          << " cm";
    } catch (const InputError& e) {
      sum << "; no evaluation (" << e.reason() << ")";
    }
  }
  report.manifest.timings_s["total"] = SecondsSince(t_all);
  report.summary = sum.str();
  return report;
}

}  // namespace

void RefineBundleOptions::Check() const {
  CheckUnder("stages.refine_bundle.loops.vocabulary.", [&] { loops.vocabulary.Check(); });
  try {
    loops.score.Check();
  } catch (const ConfigError& e) {  // loop_score.h names its keys "loop_score.<field>"
    const std::string k = e.key().rfind("loop_score.", 0) == 0 ? e.key().substr(11) : e.key();
    throw ConfigError(e.message(), "stages.refine_bundle.loops.score." + k);
  }
  CheckUnder("stages.refine_bundle.", [&] { pose_graph.Check(); });
  CheckUnder("stages.refine_bundle.", [&] { bundle_adjustment.solver.Check(); });
}

RefineBundleOptions RefineBundleOptionsFromJob(const JobSpec& job) {
  return StageOptionsFromJob<RefineBundleOptions>(job, StageId::kRefineBundle);
}

const StageDef& RefineBundleStage() {
  static const StageDef def = [] {
    StageDef d = MakeStageDef(StageId::kRefineBundle, "refined/2",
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
