// The steps of refine_bundle's Execute (refine_bundle.h describes the stage), declared here so the
// e2e tests can run them one at a time. Frames: poses are world_from_cam (world = the first
// frame's camera), indexed by frame id; metres, seconds.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "pipeline/correspondence/frame_preparer.h"
#include "pipeline/correspondence/pair_matcher.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/io/manifest.h"
#include "pipeline/io/tum_trajectory.h"
#include "pipeline/optim/bundle_adjustment.h"
#include "pipeline/optim/pose_graph.h"
#include "pipeline/registration/capture_timing.h"
#include "pipeline/registration/edge_file.h"
#include "pipeline/retrieval/loop_verification.h"
#include "pipeline/retrieval/place_recognition.h"
#include "stages/refine_bundle/refine_bundle.h"

namespace recon {

// A trajectory's pose for every ok frame of the index whose timestamp has a pose within
// tolerance_s (NearestStamp), by frame id. Throws InputError(path) for an empty trajectory.
std::vector<std::optional<Rigid3d>> PosesByFrame(const FrameIndex& index, const std::vector<StampedPose>& traj,
                                                 double tolerance_s, const std::string& path);

// The initial poses: the odometry, matched to the frames within 0.5 ms.
struct InitialPoses {
  std::vector<Rigid3d> world_from_cam;  // by frame id (identity for frames without a pose)
  std::vector<int> frames;              // frame ids with a pose, in session order
  std::vector<int> position;            // session position of each frame id (-1: no pose)
};
// Throws InputError(path) when fewer than two frames have a pose.
InitialPoses InitialPosesFromOdometry(const FrameIndex& index, const std::vector<StampedPose>& odometry,
                                      const std::string& path);

// The pose graph's edges from align_pairs' ok edges between frames with a pose: consecutive ones
// as odometry, the others as `window` says.
struct RefineGraph {
  std::vector<PoseGraphEdge> edges;
  std::vector<const PairEdge*> source;  // the pairwise edge of each graph edge (nullptr: loop)
  int64_t odometry_edges = 0, window_edges = 0;
};
RefineGraph GraphFromPairwise(const std::vector<PairEdge>& pairwise, const std::vector<int>& position,
                              WindowEdges window);

// A frame's cached features (20_features), resampled at their capture times when timing is set.
struct FeatureReader {
  std::string feat_dir;
  const CaptureTimingCompensator* timing = nullptr;
  FeatureSet operator()(frame_id_t id) const;
};

// The keyframes (every keyframe_every-th frame with a feature file).
struct Keyframes {
  std::vector<int> ids;   // frame ids, session order
  std::vector<int> slot;  // frame id -> index in ids (-1: not a keyframe)
};

// Where verification's prepared keyframes come from (frame_preparer.h): features through read,
// depth for curvatures from frames_dir.
struct KeyframeSource {
  const FrameIndex* index = nullptr;
  std::string frames_dir, feat_dir;
  FilterChainOptions chain;
  FramePreparer::FeatureRead read;
};

// One verified loop candidate.
struct LoopOutcome {
  LoopCandidate candidate;
  FramePair pair;  // i = candidate (earlier), j = query
  LoopVerification verification;
  int graph_edge = -1;       // index in the pose graph edges (accepted loops)
  std::string error;         // what VerifyPair threw
  bool over_budget = false;  // error is a MemoryBudgetError: the stage fails with it (exit 1), not as bad input
};

// Verifies every candidate (OpenMP, one slot each), in chunks of consecutive queries: a chunk's
// frames are prepared when its first pair needs them and released after its last one, so memory
// follows the chunk, not the session (a frame that is a candidate in several chunks is prepared
// in each). Errors are left in LoopOutcome::error; an unreadable keyframe throws InputError(feat_dir).
std::vector<LoopOutcome> VerifyLoopCandidates(const std::vector<LoopCandidate>& candidates, const Keyframes& kf,
                                              const KeyframeSource& source, const LoopVerificationOptions& options,
                                              uint64_t job_seed, const std::string& progress_label, bool quiet);

// Appends every accepted loop to the graph (as a loop-kind edge) and records its index.
void AddLoopEdges(std::vector<LoopOutcome>* loops, RefineGraph* graph);

// loops.tsv: one line per verified candidate, with its pose-graph outcome and its error against
// the reference poses of the frame index (when both frames have one).
std::string FormatLoopsTsv(const std::vector<LoopOutcome>& loops, const PoseGraphResult& pg, const FrameIndex& index);

}  // namespace recon
