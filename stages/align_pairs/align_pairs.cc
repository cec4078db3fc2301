#include "stages/align_pairs/align_pairs.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"
#include "pipeline/correspondence/corr_file.h"
#include "pipeline/eval/evaluation_artifacts.h"
#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/features/feature_file.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/registration/capture_timing.h"
#include "pipeline/registration/dense_rgbd.h"
#include "pipeline/registration/edge_file.h"
#include "pipeline/registration/scan_pair.h"
#include "stages/cache_features/cache_features_options.h"
#include "stages/extract_frames/laser_frame_files.h"

namespace recon {
namespace {

constexpr StageId kStage = StageId::kAlignPairs;

std::string FeatPath(const StageContext& ctx, frame_id_t id) {
  return JoinPath(ctx.DirOf(StageId::kCacheFeatures), FeatureFileName(id));
}

// Feature sets of the frames the pairs use, by frame id (read once; read-only afterwards).
using FeatureSets = std::map<frame_id_t, FeatureSet>;

// The entries of a FeatureSets, for filling them in parallel (one per loop item).
std::vector<FeatureSets::iterator> Slots(FeatureSets* sets) {
  std::vector<FeatureSets::iterator> out;
  for (auto it = sets->begin(); it != sets->end(); ++it) out.push_back(it);
  return out;
}

// Aligns one pair from its kept correspondences (and optionally its depth images).
// *readmitted: how many of RANSAC's set-aside matches joined the fit (readmit).
PairEdge AlignOne(const StageContext& ctx, const AlignPairsOptions& o, const FrameIndex& index, const FeatureSets& sets,
                  const PairCorrespondences& c, int* readmitted) {
  *readmitted = 0;
  if (c.status != PairStatus::kOk) {
    PairEdge e;
    e.pair = c.pair;
    e.reason = ToString(c.status);
    return e;
  }
  const FeatureSet& fs = sets.at(c.pair.i);
  const FeatureSet& ft = sets.at(c.pair.j);
  // The 3-D points of the matches with reason `which` (both keypoints with depth).
  auto points = [&](RejectReason which, std::vector<Eigen::Vector3d>* src, std::vector<Eigen::Vector3d>* dst) {
    for (size_t k = 0; k < c.matches.size(); ++k) {
      if (c.reasons[k] != which) continue;
      const Match& m = c.matches[k];
      if (m.s < 0 || m.t < 0 || m.s >= static_cast<int>(fs.size()) || m.t >= static_cast<int>(ft.size()))
        throw InputError(JoinPath(ctx.DirOf(StageId::kFilterCorrespondences), CorrFileName(c.pair)),
                         "match index outside the frames' keypoints (features changed? rerun filter_correspondences)");
      if (!fs.HasDepth(m.s) || !ft.HasDepth(m.t)) continue;
      src->push_back(fs.points_cam[m.s].cast<double>());
      dst->push_back(ft.points_cam[m.t].cast<double>());
    }
  };
  std::vector<Eigen::Vector3d> src, dst;
  points(RejectReason::kKept, &src, &dst);
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const PairFrames frames = LoadPairFramesIfNeeded(frames_dir, index, c.pair, o);
  const PairDepth depth = frames.depth();
  if (!o.readmit.enabled) return AlignCorrespondences(c.pair, src, dst, index.intrinsics, index.noise, o, depth);
  // readmit: a feature-only first fit (ICP, if asked for, runs once, after the second).
  PairAlignmentOptions first = o;
  first.refine = PairRefinement::kNone;
  const PairEdge e = AlignCorrespondences(c.pair, src, dst, index.intrinsics, index.noise, first, depth);
  if (!e.ok) return e;
  std::vector<Eigen::Vector3d> set_src, set_dst;
  points(RejectReason::kRansac, &set_src, &set_dst);
  const std::vector<char> ok =
      ConsistentWithMotion(set_src, set_dst, e.j_from_i, index.intrinsics, index.noise, o.readmit);
  const size_t kept = src.size();
  for (size_t k = 0; k < ok.size(); ++k)
    if (ok[k]) {
      src.push_back(set_src[k]);
      dst.push_back(set_dst[k]);
    }
  if (src.size() == kept && o.refine == PairRefinement::kNone) return e;
  const PairEdge second = AlignCorrespondences(c.pair, src, dst, index.intrinsics, index.noise, o, depth);
  if (!second.ok) return e;
  *readmitted = static_cast<int>(src.size() - kept);
  return second;
}

// The cached features of a frame resampled by the last of the passes' compensators that applies to
// it (a frame a later pass leaves alone keeps its earlier resampling); none: as cached.
using Resampling = std::vector<const CaptureTimingCompensator*>;

FeatureSet Resampled(FeatureSet fs, frame_id_t id, const Resampling& r) {
  for (auto it = r.rbegin(); it != r.rend(); ++it)
    if ((*it)->Apply(id, &fs)) break;
  return fs;
}

// The pair files listed in the correspondences manifest (sorted).
std::vector<std::string> CorrFiles(const std::string& corr_dir) {
  const Manifest corr_manifest = ReadManifest(corr_dir);
  std::vector<std::string> corr_files;
  for (const auto& [file, digest] : corr_manifest.outputs)
    if (file.size() > 5 && file.substr(file.size() - 5) == ".corr") corr_files.push_back(file);  // sorted (std::map)
  if (corr_files.empty()) throw InputError(corr_dir, "no pair files (.corr) listed in the manifest");
  return corr_files;
}

// The session's pairs and the features of their frames, handed out a chunk of pairs at a time: the
// pair files are sorted by frame ids, so a chunk's pairs share most of their frames, and no pass
// holds every pair's matches or every frame's features (the stage's memory stays flat in the
// session's length). A Spread subset is read once and held instead (the readout profile's pairs,
// aligned once per candidate readout).
class PairSource {
 public:
  using ChunkFn =
      std::function<void(size_t first, const std::vector<PairCorrespondences>& corr, const FeatureSets& sets)>;

  PairSource(const StageContext& ctx, std::vector<std::string> files)
      : ctx_(&ctx), corr_dir_(ctx.DirOf(StageId::kFilterCorrespondences)), files_(std::move(files)) {}

  size_t size() const { return files_.size(); }

  // Pairs k * size() / n for k < n (n <= size()), read now and held.
  PairSource Spread(size_t n) const {
    PairSource sub(*ctx_, {});
    for (size_t k = 0; k < n; ++k) sub.files_.push_back(files_[k * files_.size() / n]);
    sub.resident_ = std::make_shared<Chunk>(sub.Read(0, sub.files_.size(), {}));
    return sub;
  }

  // fn on every chunk in session order, the features resampled by r.
  void ForEachChunk(const Resampling& r, const ChunkFn& fn) const {
    if (resident_) {
      FeatureSets sets = resident_->sets;
      const std::vector<FeatureSets::iterator> slots = Slots(&sets);
      ParallelForEach(
          static_cast<int>(slots.size()),
          [&](int k) { slots[k]->second = Resampled(resident_->sets.at(slots[k]->first), slots[k]->first, r); },
          ctx_->stage_dir);
      fn(0, resident_->corr, sets);
      return;
    }
    for (size_t first = 0; first < files_.size(); first += kChunkPairs) {
      const Chunk c = Read(first, std::min(files_.size(), first + kChunkPairs), r);
      fn(first, c.corr, c.sets);
    }
  }

  // The frames of the pairs with matches (status ok), ascending; known once ForEachChunk has run.
  const std::set<frame_id_t>& MatchedFrames() const { return matched_frames_; }

 private:
  // Enough pairs per chunk that the threads stay busy and the frames shared with the next chunk
  // (read twice) are few; few enough that a chunk's features are a few tens of MB.
  static constexpr size_t kChunkPairs = 64;

  struct Chunk {
    std::vector<PairCorrespondences> corr;
    FeatureSets sets;  // the frames of the pairs with matches
  };

  Chunk Read(size_t begin, size_t end, const Resampling& r) const {
    Chunk c;
    c.corr.resize(end - begin);
    ParallelForEach(
        static_cast<int>(end - begin), [&](int p) { c.corr[p] = ReadCorrFile(JoinPath(corr_dir_, files_[begin + p])); },
        ctx_->stage_dir);
    for (const PairCorrespondences& pc : c.corr)
      if (pc.status == PairStatus::kOk)
        c.sets[pc.pair.i], c.sets[pc.pair.j];  // the map's shape is fixed before the fill
    const std::vector<FeatureSets::iterator> slots = Slots(&c.sets);
    ParallelForEach(
        static_cast<int>(slots.size()),
        [&](int k) {
          const frame_id_t id = slots[k]->first;
          slots[k]->second = Resampled(ReadFeatureFile(FeatPath(*ctx_, id), false).features, id, r);
        },
        ctx_->stage_dir);
    for (const auto& [id, fs] : c.sets) matched_frames_.insert(id);
    return c;
  }

  const StageContext* ctx_;
  std::string corr_dir_;
  std::vector<std::string> files_;
  std::shared_ptr<const Chunk> resident_;        // Spread: the pairs and their cached features
  mutable std::set<frame_id_t> matched_frames_;  // filled as the chunks are read
};

// The kept correspondences of the pairs that fitted, each under its pair's motion (the residuals
// the sensor estimate works on).
std::vector<FittedCorrespondence> FittedKept(const std::vector<PairCorrespondences>& corr, const FeatureSets& sets,
                                             const std::vector<PairEdge>& edges) {
  std::map<std::pair<frame_id_t, frame_id_t>, const PairEdge*> by_pair;
  for (const PairEdge& e : edges) by_pair[{e.pair.i, e.pair.j}] = &e;
  std::vector<FittedCorrespondence> out;
  for (const PairCorrespondences& c : corr) {
    auto it = by_pair.find({c.pair.i, c.pair.j});
    if (c.status != PairStatus::kOk || it == by_pair.end() || !it->second->ok) continue;
    const FeatureSet& fs = sets.at(c.pair.i);
    const FeatureSet& ft = sets.at(c.pair.j);
    const Eigen::Matrix3d R = it->second->j_from_i.R();
    for (size_t k = 0; k < c.matches.size(); ++k) {
      const Match& m = c.matches[k];
      if (c.reasons[k] != RejectReason::kKept || !fs.HasDepth(m.s) || !ft.HasDepth(m.t)) continue;
      out.push_back(
          {fs.points_cam[m.s].cast<double>(), ft.points_cam[m.t].cast<double>(), R, it->second->j_from_i.translation});
    }
  }
  return out;
}

// Aligns every pair of `pairs` (OpenMP, one pair per iteration; each result lands in its own slot),
// chunk by chunk, the features resampled by r. *readmitted: the total of AlignOne's. fitted: when
// given, gets FittedKept of at most fitted_max_pairs pairs (k * size / n for k < n, as Spread), in pair order.
std::vector<PairEdge> AlignAll(const StageContext& ctx, const AlignPairsOptions& o, const FrameIndex& index,
                               const PairSource& pairs, const Resampling& r, const std::string& label,
                               int64_t* readmitted, std::vector<FittedCorrespondence>* fitted = nullptr,
                               size_t fitted_max_pairs = std::numeric_limits<size_t>::max()) {
  const int np = static_cast<int>(pairs.size());
  std::vector<PairEdge> edges(np);
  std::vector<int> added(np, 0);
  std::vector<char> fit_pair(np, 0);
  const size_t n_fit = std::min<size_t>(np, fitted_max_pairs);
  for (size_t k = 0; k < n_fit; ++k) fit_pair[k * np / n_fit] = 1;
  if (fitted) fitted->clear();
  Progress progress(Identity(kStage).name + " " + ctx.session->name + label, np, "pairs", ctx.quiet);
  pairs.ForEachChunk(r, [&](size_t first, const std::vector<PairCorrespondences>& corr, const FeatureSets& sets) {
    ParallelForEach(
        static_cast<int>(corr.size()),
        [&](int p) {
          edges[first + p] = AlignOne(ctx, o, index, sets, corr[p], &added[first + p]);
          progress.Tick();
        },
        ctx.stage_dir);
    if (!fitted) return;
    std::vector<PairEdge> chunk(edges.begin() + first, edges.begin() + first + corr.size());
    for (size_t p = 0; p < chunk.size(); ++p)
      chunk[p].ok = chunk[p].ok && fit_pair[first + p];  // FittedKept skips them
    const std::vector<FittedCorrespondence> f = FittedKept(corr, sets, chunk);
    fitted->insert(fitted->end(), f.begin(), f.end());
  });
  progress.Done();
  *readmitted = 0;
  for (int a : added) *readmitted += a;
  return edges;
}

// The odometry: consecutive edges chained, world = camera of the first frame; a failed pair is
// bridged by the fallback (link_ok false there).
struct Chain {
  std::vector<StampedPose> trajectory;
  std::vector<bool> link_ok;  // per step f-1 -> f
  std::vector<std::string> notes;
  int64_t bridged = 0;
};

Chain ChainOdometry(const std::vector<const FrameEntry*>& frames, const std::vector<PairEdge>& edges,
                    OdometryFallback fallback) {
  std::map<std::pair<frame_id_t, frame_id_t>, const PairEdge*> by_pair;
  for (const PairEdge& e : edges) by_pair[{e.pair.i, e.pair.j}] = &e;
  Chain c;
  Rigid3d world_from_cam;  // identity for the first frame
  Rigid3d last_motion;     // j_from_i of the last good step
  for (size_t f = 0; f < frames.size(); ++f) {
    if (f > 0) {
      auto it = by_pair.find({frames[f - 1]->id, frames[f]->id});
      Rigid3d step;
      if (it != by_pair.end() && it->second->ok) {
        step = it->second->j_from_i;
        last_motion = step;
        c.link_ok.push_back(true);
      } else {
        ++c.bridged;
        c.link_ok.push_back(false);
        step = fallback == OdometryFallback::kIdentity ? Rigid3d() : last_motion;  // constant_velocity, icp (rejected)
        c.notes.push_back("frame " + std::to_string(frames[f]->id) + ": pair failed (" +
                          (it == by_pair.end() ? std::string("no pair") : it->second->reason) + "), " +
                          OdometryFallbackChoices().NameOf(fallback));
      }
      world_from_cam = world_from_cam * step.Inverse();
    }
    c.trajectory.push_back({frames[f]->timestamp_ns * 1e-9, world_from_cam});
  }
  return c;
}

constexpr const char* kRescueMethod = "icp rescue";  // pair_alignment.h RescueByIcp's method

// What the hybrid step did (counts for the manifest and the summary).
struct HybridCounts {
  int weak = 0;             // feature fits that failed the depth test
  int replaced = 0;         // weak feature fits replaced by a dense result
  int failed_by_dense = 0;  // failed pairs aligned by a dense result
  int rescued = 0;          // failed pairs aligned by the depth-only ICP rescue
};

// One candidate motion of a pair under the shared residual (HybridAlignOptions).
struct Candidate {
  PairEdge edge;
  double cost = 1.0;
  bool accepted = false;
};

Candidate ScoreCandidate(const PairEdge& e, const RegistrationCloud& src, const RegistrationCloud& dst,
                         const AlignPairsOptions& o) {
  Candidate c;
  c.edge = e;
  const IcpResult s = ScoreAlignment(src, dst, e.j_from_i, o.icp);
  c.cost = TruncatedAlignmentCost(s, o.icp.max_correspondence_distance_m);
  c.accepted = s.fitness >= o.icp_rescue.min_fitness && s.inlier_rmse_m <= o.icp_rescue.max_inlier_rmse_m;
  if (e.method.rfind("dense", 0) == 0) {  // the dense result's quality is the depth score's
    c.edge.fitness = s.fitness;
    c.edge.inlier_rmse_m = s.inlier_rmse_m;
    c.edge.inliers = s.num_inliers;
    c.edge.information = s.information;
  }
  return c;
}

PairEdge DenseEdge(const PairEdge& base, const DenseRgbdResult& d, const char* method) {
  PairEdge e;
  e.pair = base.pair;
  e.ok = d.ok;
  e.reason = d.ok ? "ok" : d.status;
  e.method = method;
  e.correspondences = base.correspondences;
  e.j_from_i = d.j_from_i;
  e.converged = d.ok;
  return e;
}

// fallback "icp": each failed consecutive pair, in session order, aligned by depth alone from the
// last measured step (pair_alignment.h RescueByIcp); an accepted result replaces the failed edge.
// Returns the number of pairs rescued.
int RescueFailedSteps(const StageContext& ctx, const AlignPairsOptions& o, const FrameIndex& index,
                      const std::vector<const FrameEntry*>& frames, std::vector<PairEdge>* edges) {
  std::map<std::pair<frame_id_t, frame_id_t>, size_t> by_pair;
  for (size_t k = 0; k < edges->size(); ++k) by_pair[{(*edges)[k].pair.i, (*edges)[k].pair.j}] = k;
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  Rigid3d last_motion;
  int rescued = 0;
  for (size_t f = 1; f < frames.size(); ++f) {
    auto it = by_pair.find({frames[f - 1]->id, frames[f]->id});
    if (it == by_pair.end()) continue;
    PairEdge& e = (*edges)[it->second];
    if (!e.ok) {
      const Frame a = LoadExtractedFrame(frames_dir, index, *frames[f - 1]);
      const Frame b = LoadExtractedFrame(frames_dir, index, *frames[f]);
      PairEdge r = RescueByIcp(e.pair, a, b, last_motion, o.icp, o.icp_rescue);
      r.correspondences = e.correspondences;
      if (r.ok) {
        e = r;
        ++rescued;
      } else {
        e.reason += "; " + r.reason;
      }
    }
    if (e.ok) last_motion = e.j_from_i;
  }
  return rescued;
}

// The hybrid step, once, after the capture-timing passes (the dense alignment works on the images
// as captured, so the passes, which resample keypoints, would not change it): per consecutive
// pair in session order (the neighbouring motion is the last measured step), weak feature fits
// and, with fallback icp, failed or depth-only-rescued pairs get the dense candidates; the kept
// candidate replaces the edge (HybridAlignOptions). Before it the chain is the passes' (feature
// fits, depth-only rescue), so sessions without weak pairs are unchanged by it.
HybridCounts HybridSteps(const StageContext& ctx, const AlignPairsOptions& o, const FrameIndex& index,
                         const std::vector<const FrameEntry*>& frames, std::vector<PairEdge>* edges) {
  std::map<std::pair<frame_id_t, frame_id_t>, size_t> by_pair;
  for (size_t k = 0; k < edges->size(); ++k) by_pair[{(*edges)[k].pair.i, (*edges)[k].pair.j}] = k;
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const bool rescue = o.fallback == OdometryFallback::kIcp;
  HybridCounts n;
  for (const PairEdge& e : *edges) n.rescued += e.ok && e.method == kRescueMethod;
  if (!o.hybrid.enabled) return n;
  Rigid3d last_motion;
  for (size_t f = 1; f < frames.size(); ++f) {
    auto it = by_pair.find({frames[f - 1]->id, frames[f]->id});
    if (it == by_pair.end()) continue;
    PairEdge& e = (*edges)[it->second];
    const bool rescued = e.ok && e.method == kRescueMethod;
    // Weak: a feature fit refine_bundle's loop test would not accept.
    const bool weak =
        e.ok && !rescued && (e.inliers < o.hybrid.min_inliers || e.inlier_rmse_m > o.hybrid.max_inlier_rmse_m);
    if (!weak && !((rescued || !e.ok) && rescue)) {
      if (e.ok) last_motion = e.j_from_i;
      continue;
    }
    const Frame a = LoadExtractedFrame(frames_dir, index, *frames[f - 1]);
    const Frame b = LoadExtractedFrame(frames_dir, index, *frames[f]);
    const RegistrationCloud src = CloudFromDepth(a.depth_m, a.intrinsics, o.icp.cloud);
    const RegistrationCloud dst = CloudFromDepth(b.depth_m, b.intrinsics, o.icp.cloud);
    std::vector<Candidate> cands;
    if (weak) {
      ++n.weak;
      cands.push_back(ScoreCandidate(e, src, dst, o));
      cands.back().accepted = true;  // kept unless a dense result passes the test and scores better
      const PairEdge d = DenseEdge(e, AlignDenseRgbd(a, b, e.j_from_i), "dense rgbd from features");
      if (d.ok) cands.push_back(ScoreCandidate(d, src, dst, o));
    }
    if (rescued) {  // the depth-only result is a start too, as the feature fit is for weak pairs
      const PairEdge r = DenseEdge(e, AlignDenseRgbd(a, b, e.j_from_i), "dense rgbd from icp rescue");
      if (r.ok) cands.push_back(ScoreCandidate(r, src, dst, o));
    }
    const PairEdge d = DenseEdge(e, AlignDenseRgbd(a, b, last_motion), "dense rgbd from neighbour motion");
    if (d.ok) cands.push_back(ScoreCandidate(d, src, dst, o));
    // A depth-only rescue stays only when no colour+depth result passes: ranked by the depth cost,
    // the depth-only ICP would win by construction (it minimises that cost), not by being right.
    const Candidate* best = nullptr;
    for (const Candidate& c : cands)
      if (c.accepted && (best == nullptr || c.cost < best->cost)) best = &c;
    if (best != nullptr && best->edge.method != e.method) {
      if (weak) {
        ++n.replaced;
      } else {
        ++n.failed_by_dense;
        n.rescued -= rescued;
      }
      e = best->edge;
    } else if (!e.ok) {
      e.reason += d.ok ? "; dense rejected by the depth test" : "; dense: " + d.reason;
    }
    if (e.ok) last_motion = e.j_from_i;
  }
  return n;
}

// Capture-time compensation (registration/capture_timing.h) under the motion of `chain`: resamples a
// frame's keypoints from its cached features (PairSource applies it as the chunks are read).
std::unique_ptr<CaptureTimingCompensator> Compensator(const StageContext& ctx, const AlignPairsOptions& o,
                                                      const FrameIndex& index,
                                                      const std::vector<const FrameEntry*>& frames,
                                                      const Chain& chain) {
  std::vector<Rigid3d> poses;
  for (const StampedPose& p : chain.trajectory) poses.push_back(p.world_from_cam);
  return std::make_unique<CaptureTimingCompensator>(
      index, ctx.DirOf(StageId::kExtractFrames), frames, poses, chain.link_ok,
      CacheFeaturesOptionsFromJob(*ctx.job).depth_window_px, o.capture_timing.min_delay_s);
}

// The pair files listed in the correspondences manifest (sorted), read in parallel.
std::vector<PairCorrespondences> ReadCorrespondences(const std::string& corr_dir, const std::string& error_path) {
  const std::vector<std::string> corr_files = CorrFiles(corr_dir);
  std::vector<PairCorrespondences> corr(corr_files.size());
  ParallelForEach(
      static_cast<int>(corr.size()), [&](int p) { corr[p] = ReadCorrFile(JoinPath(corr_dir, corr_files[p])); },
      error_path);
  return corr;
}

// Every pair aligned, failed steps rescued (fallback icp) and the odometry chained; then, with
// capture-timing compensation, realigned from resampled keypoints until nothing changes.
struct Odometry {
  std::vector<PairEdge> edges;
  Chain chain;
  HybridCounts hybrid;
  int64_t readmitted = 0;
  int compensated_frames = 0;
};

Odometry AlignAndChain(const StageContext& ctx, const AlignPairsOptions& o, const FrameIndex& index,
                       const PairSource& pairs) {
  const std::vector<const FrameEntry*> frames = index.OkFrames();
  Odometry od;
  Resampling resampling;
  std::vector<std::unique_ptr<CaptureTimingCompensator>> passes;
  auto align = [&](const std::string& label) {
    od.edges = AlignAll(ctx, o, index, pairs, resampling, label, &od.readmitted);
    if (o.fallback == OdometryFallback::kIcp) RescueFailedSteps(ctx, o, index, frames, &od.edges);
    od.chain = ChainOdometry(frames, od.edges, o.fallback);
  };
  align("");
  if (o.capture_timing.compensate) {
    for (int pass = 0; pass < o.capture_timing.passes; ++pass) {
      passes.push_back(Compensator(ctx, o, index, frames, od.chain));
      od.compensated_frames = 0;
      for (frame_id_t f : pairs.MatchedFrames()) od.compensated_frames += passes.back()->Applies(f);
      if (od.compensated_frames == 0) break;
      resampling.push_back(passes.back().get());
      align(" (capture timing)");
    }
  }
  od.hybrid = HybridSteps(ctx, o, index, frames, &od.edges);
  if (od.hybrid.weak > 0 || od.hybrid.failed_by_dense > 0) od.chain = ChainOdometry(frames, od.edges, o.fallback);
  return od;
}

// Sources whose folders carry no frame times: the readers number the frames at a nominal 30 Hz
// (sources/frame_source.cc: 7-Scenes, Open3D). The readout profile turns the motion between frames
// into a time shift per image row through the frame intervals; with nominal intervals (frames may
// be dropped or unevenly spaced) the motion per second is unknown, so a readout in seconds is not
// identifiable, and the profile's minimum would absorb whatever else grows with the motion (on
// 7-Scenes the colour/depth misregistration). The readout keeps the job's value there.
bool HasNominalFrameTimes(SourceType t) { return t == SourceType::kSevenScenes || t == SourceType::kOpen3d; }
constexpr const char* kNominalTimesNote =
    "not estimated: the session's frame times are nominal (the source has no timestamps), so a readout time is "
    "not identifiable; the job's value kept";

// The session's sensor model from its own fits (registration/sensor_estimate.h): the depth noise
// from a first pass's residuals, then the readout time by the profile of the fits' robust cost
// over candidate readouts (keypoints resampled at their capture time under the first pass's
// motion), then the depth noise again at that readout. *index gets the estimate's values.
SensorEstimate EstimateSensor(const StageContext& ctx, const AlignPairsOptions& o, const PairSource& pairs,
                              FrameIndex* index) {
  const SensorEstimateOptions& so = o.sensor_estimate;
  SensorEstimate est;
  auto fixed = [](double v, const char* why) {
    EstimatedParameter p;
    p.value = v;
    p.note = why;
    return p;
  };
  est.colour_readout_s = fixed(index->timing.colour_readout_s, "fixed by the job");
  est.depth_sigma_coeff_per_m = fixed(index->noise.depth_sigma_coeff_per_m, "fixed by the job");
  est.depth_readout_s = fixed(index->timing.depth_readout_s, "fixed by the job");
  const bool want_noise = so.depth_noise == SensorParameterMode::kEstimate;
  bool want_readout = so.colour_readout == SensorParameterMode::kEstimate;
  if (want_readout && !o.capture_timing.compensate) {
    est.colour_readout_s.note = "not estimated: capture_timing.compensate is off";
    want_readout = false;
  }
  if (want_readout && HasNominalFrameTimes(ctx.session->source)) {
    est.colour_readout_s.note = kNominalTimesNote;
    est.depth_readout_s.note = kNominalTimesNote;
    want_readout = false;
  }
  if (!want_noise && !want_readout) return est;
  // Noise bounds: from the sensor's random error alone to 100 times the Kinect's.
  constexpr double kCoeffLo = 1e-4, kCoeffHi = 0.15;
  int64_t unused = 0;
  std::vector<FittedCorrespondence> kept;
  std::vector<PairEdge> edges = AlignAll(ctx, o, *index, pairs, {}, " (sensor estimate)", &unused, &kept,
                                         static_cast<size_t>(so.noise_max_pairs));
  est.correspondences = static_cast<int>(kept.size());
  if (want_noise) {
    est.depth_sigma_coeff_per_m = EstimateDepthNoise(kept, index->intrinsics, index->noise, kCoeffLo, kCoeffHi, so);
    index->noise.depth_sigma_coeff_per_m = est.depth_sigma_coeff_per_m.value;
  }
  std::vector<FittedCorrespondence>().swap(kept);  // not held through the profile
  if (!want_readout) return est;
  const std::vector<const FrameEntry*> frames = index->OkFrames();
  const Chain chain = ChainOdometry(frames, edges, o.fallback);
  // The profile on an evenly spread subset of the pairs, so that its cost stays bounded.
  const PairSource sub = pairs.Spread(std::min<size_t>(pairs.size(), static_cast<size_t>(so.max_pairs)));
  size_t sub_kept = 0;
  sub.ForEachChunk({}, [&](size_t, const std::vector<PairCorrespondences>& corr, const FeatureSets& measured) {
    sub_kept += FittedKept(corr, measured, edges).size();
  });
  std::vector<std::pair<double, double>> profile;
  for (int k = 0; k < so.readout_steps; ++k) {
    const double r = so.readout_max_s * k / (so.readout_steps - 1);
    FrameIndex candidate = *index;
    candidate.timing.colour_readout_s = r;
    if (so.depth_readout == DepthReadoutMode::kTied) candidate.timing.depth_readout_s = r;
    const std::unique_ptr<CaptureTimingCompensator> comp = Compensator(ctx, o, candidate, frames, chain);
    std::vector<FittedCorrespondence> fitted;
    AlignAll(ctx, o, candidate, sub, {comp.get()}, " (sensor estimate)", &unused, &fitted);
    // Per correspondence, scaled to the first pass's count: resampling drops keypoints whose
    // shifted position has no depth, which must not count as a better fit.
    const double mean =
        RobustFitCost(fitted, index->intrinsics, index->noise, so.huber_scale) / std::max<size_t>(1, fitted.size());
    profile.push_back({r, mean * static_cast<double>(sub_kept)});
  }
  // Constrained means: known to better than the grid's spacing.
  est.colour_readout_s = MinimumOfProfile(profile, index->timing.colour_readout_s, so.min_profile_range,
                                          so.readout_max_s / (so.readout_steps - 1));
  index->timing.colour_readout_s = est.colour_readout_s.value;
  if (so.depth_readout == DepthReadoutMode::kTied) {
    est.depth_readout_s = est.colour_readout_s;
    est.depth_readout_s.note = "tied to the colour readout (" + est.colour_readout_s.note + ")";
    est.depth_readout_s.profile.clear();
    index->timing.depth_readout_s = est.depth_readout_s.value;
  }
  if (want_noise && est.colour_readout_s.estimated) {  // the noise that is left once the readout is compensated
    const std::unique_ptr<CaptureTimingCompensator> comp = Compensator(ctx, o, *index, frames, chain);
    AlignAll(ctx, o, *index, pairs, {comp.get()}, " (sensor estimate)", &unused, &kept,
             static_cast<size_t>(so.noise_max_pairs));
    est.depth_sigma_coeff_per_m = EstimateDepthNoise(kept, index->intrinsics, index->noise, kCoeffLo, kCoeffHi, so);
    index->noise.depth_sigma_coeff_per_m = est.depth_sigma_coeff_per_m.value;
  }
  return est;
}

// edges.tsv: one line per pair.
std::string FormatEdgesTsv(const std::vector<PairEdge>& edges) {
  std::string tsv =
      "# i\tj\tok\treason\tmethod\tcorrespondences\tinliers\titerations\tconverged\tfitness\tinlier_rmse_m\t"
      "rotation_deg\ttranslation_m\n";
  for (const PairEdge& e : edges)
    tsv +=
        fmt::format("{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{:.4f}\t{:.6f}\t{:.4f}\t{:.5f}\n", e.pair.i, e.pair.j,
                    e.ok ? 1 : 0, e.reason, e.method, e.correspondences, e.inliers, e.iterations, e.converged ? 1 : 0,
                    e.fitness, e.inlier_rmse_m, e.j_from_i.AngleRad() * 180 / M_PI, e.j_from_i.translation.norm());
  return tsv;
}

// trajectory.tum, edges.bin and edges.tsv, with the pairs' counts and failures.
void WriteOdometry(const StageContext& ctx, const Odometry& od, StageReport* report) {
  std::string header = "odometry of session " + ctx.session->name +
                       ": camera-to-world, world = first frame's camera; chained consecutive pairs";
  for (const auto& n : od.chain.notes) header += "\nbridged: " + n;
  const std::string traj_text = FormatTumTrajectory(od.chain.trajectory, header);
  WriteFileAtomic(JoinPath(ctx.stage_dir, "trajectory.tum"), traj_text);
  report->manifest.outputs["trajectory.tum"] = Sha256Hex(traj_text);
  report->manifest.outputs["edges.bin"] = WriteEdgeFile(JoinPath(ctx.stage_dir, "edges.bin"), od.edges);
  const std::string tsv = FormatEdgesTsv(od.edges);
  WriteFileAtomic(JoinPath(ctx.stage_dir, "edges.tsv"), tsv);
  report->manifest.outputs["edges.tsv"] = Sha256Hex(tsv);
  int64_t failed = 0;
  for (const PairEdge& e : od.edges) {
    failed += !e.ok;
    if (!e.ok)
      report->failures.push_back({static_cast<int64_t>(e.pair.i), e.reason,
                                  "pair " + std::to_string(e.pair.i) + "-" + std::to_string(e.pair.j)});
  }
  report->manifest.counts["pairs"] = static_cast<int64_t>(od.edges.size());
  report->manifest.counts["pairs_failed"] = failed;
  report->manifest.counts["frames_bridged"] = od.chain.bridged;
  report->summary = fmt::format("{} pairs, {} failed, {} bridged", od.edges.size(), failed, od.chain.bridged);
}

// Laser sessions: sensor_estimate.yaml with the job's values and why nothing was estimated.
SensorEstimate LaserSensorNote(const FrameIndex& index) {
  const char* why = "not estimated: laser session (the model is a camera's readout and its depth noise)";
  SensorEstimate est;
  est.colour_readout_s.value = index.timing.colour_readout_s;
  est.depth_readout_s.value = index.timing.depth_readout_s;
  est.depth_sigma_coeff_per_m.value = index.noise.depth_sigma_coeff_per_m;
  for (EstimatedParameter* p : {&est.colour_readout_s, &est.depth_readout_s, &est.depth_sigma_coeff_per_m})
    p->note = why;
  return est;
}

// One laser pair: coarse-to-fine ICP on the clouds (registration/scan_pair.h) from the first
// initial guess whose result reaches min_fitness: the closed-form fit of the kept correspondences
// (keypoints' own points), the scans' odometry (when both have it), global registration (no guess).
// When none does, the best-fitting result is reported as the failure.
// The registration settings of a laser session's pairs: the clouds' (voxels, radii in voxels) or,
// for sparse feature-point images, those of lo.points.
struct LaserPairSettings {
  IcpOptions icp;
  std::vector<double> radii_m;
  GlobalRegistrationOptions global;
};

LaserPairSettings PairSettings(const LaserAlignOptions& lo, bool sparse_points) {
  LaserPairSettings s{lo.icp, {}, sparse_points ? lo.points.global : lo.global};
  if (sparse_points) {
    s.icp.method = lo.points.icp_method;
    s.radii_m = lo.points.radius_schedule_m;
  } else {
    for (double v : lo.radius_schedule_voxels) s.radii_m.push_back(v * lo.voxel_size_m);
  }
  return s;
}

PairEdge AlignLaserPair(const PairCorrespondences& c, const FeatureSets& sets, const RegistrationCloud& src,
                        const RegistrationCloud& dst, const std::optional<Rigid3d>& odometry_j_from_i,
                        const LaserAlignOptions& lo, const LaserPairSettings& settings) {
  PairEdge e;
  e.pair = c.pair;
  std::optional<Rigid3d> feature_guess;
  if (c.status == PairStatus::kOk) {
    const FeatureSet& fs = sets.at(c.pair.i);
    const FeatureSet& ft = sets.at(c.pair.j);
    std::vector<Eigen::Vector3d> a, b;
    for (size_t k = 0; k < c.matches.size(); ++k) {
      const Match& m = c.matches[k];
      if (c.reasons[k] != RejectReason::kKept || m.s < 0 || m.t < 0 || m.s >= static_cast<int>(fs.size()) ||
          m.t >= static_cast<int>(ft.size()) || !fs.HasDepth(m.s) || !ft.HasDepth(m.t))
        continue;
      a.push_back(fs.points_cam[m.s].cast<double>());
      b.push_back(ft.points_cam[m.t].cast<double>());
    }
    e.correspondences = static_cast<int>(a.size());
    const RigidFitResult fit = FitRigid(a, b);
    if (fit.ok()) feature_guess = fit.target_from_source;
  }
  IcpResult best;
  best.status = std::string("features: ") + ToString(c.status);
  std::string tried;
  auto attempt = [&](const Rigid3d& guess, const char* method) {
    const ScanPairResult r = RegisterScanPair(src, dst, guess, settings.icp, settings.radii_m);
    tried += fmt::format("{}{} {:.3f}", tried.empty() ? "" : ", ", method, r.icp.fitness);
    if (r.icp.fitness > best.fitness || e.method.empty()) {
      best = r.icp;
      e.method = method;
    }
    return r.icp.fitness >= lo.min_fitness;
  };
  bool ok = feature_guess && attempt(*feature_guess, "svd+icp");
  if (!ok && odometry_j_from_i) ok = attempt(*odometry_j_from_i, "odometry+icp");
  if (!ok && lo.global_fallback) {
    const GlobalRegistrationResult g = RegisterGlobal(src, dst, settings.global);
    if (g.success)
      ok = attempt(g.target_from_source, "global+icp");
    else
      tried += std::string(tried.empty() ? "" : ", ") + "global: " + g.status;
  }
  if (e.method.empty()) e.method = "none";
  e.ok = ok;
  e.reason = ok ? "ok" : "laser: " + (tried.empty() ? best.status : tried) + " (fitness < min_fitness)";
  e.j_from_i = best.target_from_source;
  e.information = best.information;
  e.fitness = best.fitness;
  e.inlier_rmse_m = best.inlier_rmse_m;
  e.iterations = best.iterations;
  e.converged = best.converged;
  e.inliers = best.num_inliers;
  return e;
}

// The scans' odometry of 10_frames (sensor_odometry.tum, absent for sources without one) by frame id.
std::map<frame_id_t, Rigid3d> ReadSensorOdometry(const std::string& frames_dir, const FrameIndex& index) {
  std::map<frame_id_t, Rigid3d> out;
  const std::string path = JoinPath(frames_dir, kSensorOdometryName);
  if (!FileExists(path)) return out;
  const std::vector<StampedPose> traj = ReadTumTrajectory(path);
  std::vector<double> stamps;
  for (const StampedPose& p : traj) stamps.push_back(p.timestamp_s);
  for (const FrameEntry* f : index.OkFrames())
    if (const std::optional<size_t> k = NearestStamp(stamps, f->timestamp_ns * 1e-9, 5e-4))
      out[f->id] = traj[*k].world_from_cam;
  return out;
}

// align_pairs for a laser session: every pair by AlignLaserPair, chained into the odometry;
// no sensor estimate, readmission or capture-timing compensation (camera models).
StageReport ExecuteLaser(const StageContext& ctx, const AlignPairsOptions& o, const FrameIndex& index) {
  const LaserAlignOptions& lo = o.laser;
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<PairCorrespondences> corr =
      ReadCorrespondences(ctx.DirOf(StageId::kFilterCorrespondences), ctx.stage_dir);
  FeatureSets sets;
  for (const PairCorrespondences& c : corr) sets[c.pair.i], sets[c.pair.j];  // every pair's frames
  const std::vector<FeatureSets::iterator> slots = Slots(&sets);
  // Sparse feature-point images: every point as it is (the organised normals need dense neighbours).
  const bool sparse_points = ctx.session->source == SourceType::kPoints;
  const LaserPairSettings settings = PairSettings(lo, sparse_points);
  std::map<frame_id_t, RegistrationCloud> clouds;
  for (auto& [id, fs] : sets) clouds[id];
  ParallelForEach(
      static_cast<int>(slots.size()),
      [&](int k) {
        const frame_id_t id = slots[k]->first;
        slots[k]->second = ReadFeatureFile(FeatPath(ctx, id), false).features;
        clouds.at(id) = sparse_points ? ReadLaserReturns(frames_dir, index, index.frames[id])
                                      : ReadLaserCloud(frames_dir, index, index.frames[id], lo.voxel_size_m);
      },
      ctx.stage_dir);
  StageReport report;
  const std::string sensor_text = FormatSensorEstimate(LaserSensorNote(index));
  WriteFileAtomic(JoinPath(ctx.stage_dir, kSensorEstimateName), sensor_text);
  report.manifest.outputs[kSensorEstimateName] = Sha256Hex(sensor_text);
  const std::map<frame_id_t, Rigid3d> odometry = ReadSensorOdometry(frames_dir, index);
  Odometry od;
  od.edges.resize(corr.size());
  Progress progress(Identity(kStage).name + " " + ctx.session->name, static_cast<int>(corr.size()), "pairs", ctx.quiet);
  ParallelForEach(
      static_cast<int>(corr.size()),
      [&](int p) {
        const FramePair pr = corr[p].pair;
        std::optional<Rigid3d> odo;
        if (odometry.count(pr.i) && odometry.count(pr.j)) odo = odometry.at(pr.j).Inverse() * odometry.at(pr.i);
        od.edges[p] = AlignLaserPair(corr[p], sets, clouds.at(pr.i), clouds.at(pr.j), odo, lo, settings);
        progress.Tick();
      },
      ctx.stage_dir);
  progress.Done();
  od.chain = ChainOdometry(index.OkFrames(), od.edges,
                           o.fallback == OdometryFallback::kIcp ? OdometryFallback::kConstantVelocity : o.fallback);
  report.manifest.timings_s["align"] = SecondsSince(t0);
  WriteOdometry(ctx, od, &report);
  int64_t by_global = 0, by_odometry = 0;
  for (const PairEdge& e : od.edges) {
    by_global += e.ok && e.method == "global+icp";
    by_odometry += e.ok && e.method == "odometry+icp";
  }
  report.manifest.counts["pairs_by_global_registration"] = by_global;
  report.manifest.counts["pairs_from_sensor_odometry"] = by_odometry;
  report.summary += fmt::format(
      "; laser: ICP on the clouds ({} pairs from the scans' odometry, {} by global registration), no sensor estimate",
      by_odometry, by_global);
  const EvaluationOutcome ev =
      WriteEvaluationArtifacts(ctx.stage_dir, ReadListedReference(frames_dir),
                               {{"odometry", "odometry", od.chain.trajectory}}, o.evaluation, &report.manifest.outputs);
  if (ev.evaluated)
    report.summary += fmt::format("; ATE RMSE {:.2f} cm (max {:.2f} cm)", ev.evaluations[0].ate.trans_m.rmse * 100,
                                  ev.evaluations[0].ate.trans_m.max * 100);
  FailAboveFraction(report.manifest.counts["pairs_failed"], static_cast<int64_t>(od.edges.size()),
                    o.max_failed_fraction, "pairs", &report);
  return report;
}

StageReport Execute(const StageContext& ctx, const StagePlan&) {
  const AlignPairsOptions o = AlignPairsOptionsFromJob(*ctx.job);
  if (IsLaserSource(ctx.session->source))
    return ExecuteLaser(ctx, o, ReadFrameIndex(JoinPath(ctx.DirOf(StageId::kExtractFrames), kFrameIndexName)));
  const std::string frames_dir = ctx.DirOf(StageId::kExtractFrames);
  const std::string corr_dir = ctx.DirOf(StageId::kFilterCorrespondences);
  FrameIndex index = ReadFrameIndex(JoinPath(frames_dir, kFrameIndexName));
  const auto t0 = std::chrono::steady_clock::now();
  const PairSource pairs(ctx, CorrFiles(corr_dir));
  StageReport report;
  const SensorEstimate sensor = EstimateSensor(ctx, o, pairs, &index);
  report.manifest.timings_s["sensor_estimate"] = SecondsSince(t0);
  const std::string sensor_text = FormatSensorEstimate(sensor);
  WriteFileAtomic(JoinPath(ctx.stage_dir, kSensorEstimateName), sensor_text);
  report.manifest.outputs[kSensorEstimateName] = Sha256Hex(sensor_text);
  const Odometry od = AlignAndChain(ctx, o, index, pairs);
  report.manifest.counts["pairs_rescued_by_icp"] = od.hybrid.rescued;
  report.manifest.counts["pairs_weak_feature_fit"] = od.hybrid.weak;
  report.manifest.counts["pairs_weak_replaced_by_dense"] = od.hybrid.replaced;
  report.manifest.counts["pairs_failed_aligned_by_dense"] = od.hybrid.failed_by_dense;
  report.manifest.counts["correspondences_readmitted"] = od.readmitted;
  report.manifest.timings_s["align"] = SecondsSince(t0);
  report.manifest.counts["frames_capture_timing_compensated"] = od.compensated_frames;
  WriteOdometry(ctx, od, &report);
  report.summary += fmt::format(
      "; hybrid: {} weak feature fits ({} replaced by dense rgbd), failed pairs aligned by dense rgbd {}, by icp "
      "rescue {}",
      od.hybrid.weak, od.hybrid.replaced, od.hybrid.failed_by_dense, od.hybrid.rescued);
  report.summary += "; " + sensor.Summary();

  const EvaluationOutcome ev =
      WriteEvaluationArtifacts(ctx.stage_dir, ReadListedReference(frames_dir),
                               {{"odometry", "odometry", od.chain.trajectory}}, o.evaluation, &report.manifest.outputs);
  if (ev.evaluated) {
    const TrajectoryEvaluation& e = ev.evaluations[0];
    // A session shorter than the RPE interval has no RPE pairs: "-", not a 0 that reads as perfect.
    const std::string rpe =
        e.rpe_seconds.num_pairs > 0
            ? fmt::format("{:.2f} cm / {:.2f} deg", e.rpe_seconds.trans_m.rmse * 100, e.rpe_seconds.rot_deg.rmse)
            : std::string("- (no pairs 1 s apart)");
    report.summary += fmt::format("; ATE RMSE {:.2f} cm (max {:.2f} cm), RPE 1 s {} ({} poses)",
                                  e.ate.trans_m.rmse * 100, e.ate.trans_m.max * 100, rpe, e.num_associated);
  } else if (!ev.failure.empty()) {
    report.summary += "; no evaluation (" + ev.failure + ")";
  }
  FailAboveFraction(report.manifest.counts["pairs_failed"], static_cast<int64_t>(od.edges.size()),
                    o.max_failed_fraction, "pairs", &report);
  return report;
}

}  // namespace

const StageDef& AlignPairsStage() {
  static const StageDef def = [] {
    // pairwise/6: laser clouds keep the far returns' window normals (results change without an option).
    StageDef d =
        MakeStageDef(StageId::kAlignPairs, "pairwise/6",
                     "closed-form SVD per pair, iterated to an MSE threshold, optional ICP; odometry + ATE/RPE",
                     {{StageId::kExtractFrames, "frames"},
                      {StageId::kCacheFeatures, "features"},
                      {StageId::kFilterCorrespondences, "correspondences"}},
                     AlignPairsOptionsFromJob);
    d.plan = [](const StageContext& ctx) {
      StagePlan p;
      p.config_hash = ConfigHash(
          Identity(StageId::kAlignPairs).name,
          AlignPairsHashYaml(AlignPairsOptionsFromJob(*ctx.job), IsLaserSource(ctx.session->source)), *ctx.session);
      return p;
    };
    d.execute = Execute;
    return d;
  }();
  return def;
}

}  // namespace recon
