// Registration of a sequence of scans (laser scans, sparse feature-point images) into one world
// frame, as slam6d does it (seed 001):
//  - sequential: each scan registered by ICP (registration/icp.h) either to its predecessor
//    (kPairwise, "odometry" by scan matching) or to the union of all scans registered so far
//    (kMetascan); the initial guess is the odometry when given, else global registration to the
//    predecessor (registration/global_registration.h) when global_initial, else the predecessor's
//    pose (no motion);
//  - global relaxation (Lu-Milios style, "global matching"): ICP between overlapping pairs (i, j)
//    from the current poses gives an edge j_from_i with its information (icp.h's point-to-plane or
//    point-to-point Hessian); all edges go into the Ceres pose graph (optim/pose_graph.h, every
//    edge trusted: kind kOdometry, so no loop-outlier handling), which moves all poses at once; then
//    each pair's ICP continues from its last edge with the new closest points, until no pose moves
//    more than the stop thresholds or max_rounds is reached.
// Pairs (chosen once, at the initial poses): each scan's max_neighbours nearest scans by sensor
// position (a k-d tree) that are within max_pair_distance_m (0 = no limit) and whose world bounding
// boxes (grown by the ICP radius) meet; a pair whose first-round ICP fitness reaches min_overlap is an
// edge in every later round, the others are not tried again. A pair's ICP source is the scan the
// other covers better at the first round's guess (registration/scan_pair.h, as align_pairs), kept
// for the later rounds.
// Frames: scans in their own sensor frames, metres; poses world_from_scan; the first scan is the
// world (its pose is the identity and stays fixed).
// A pair overlaps when its ICP fitness is >= min_overlap: the larger of both directions' shares
// of points with a point of the other scan within icp.max_correspondence_distance_m
// (ScoreScanPair in registration/scan_pair.h, as align_pairs scores laser pairs).
// Determinism: the pairs' ICP runs in parallel (OpenMP) into fixed slots; the pose graph is
// bit-identical for any thread count (pose_graph.h), so results are too.
// Failure: never throws on bad geometry (a scan whose ICP fails keeps its initial guess; a scan with no
// overlapping pair stays where it is); bad options throw ConfigError.
#pragma once

#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"
#include "pipeline/optim/pose_graph.h"
#include "pipeline/registration/cloud.h"
#include "pipeline/registration/global_registration.h"
#include "pipeline/registration/icp.h"

namespace recon {

struct ScanRelaxationOptions {
  IcpOptions icp;                    // the pair ICP (icp.cloud is not used: clouds are given)
  double min_overlap = 0.3;          // a pair is an edge when its (two-way) ICP fitness is at least this; (0, 1]
  double max_pair_distance_m = 0.0;  // only pairs whose sensors are closer than this, m; 0 = all pairs
  int max_neighbours = 8;            // each scan tries its this many nearest scans at most; 0 = no limit
  int max_rounds = 20;               // match-and-solve rounds at most; >= 1
  double stop_translation_m = 1e-4;  // stop when no pose moved more than this in a round, m; > 0
  double stop_rotation_deg = 0.01;   // ... and no pose turned more than this, deg; > 0
  PoseGraphOptions pose_graph;       // the solve (solver controls; edges are all kOdometry)
  // Throws ConfigError naming "relaxation.<field>" (icp.Check(), pose_graph.Check() too).
  void Check() const;
};

struct ScanRelaxationResult {
  std::vector<Rigid3d> world_from_scan;    // relaxed, first = identity
  std::vector<FramePair> edges;            // overlapping pairs of the last round (i < j)
  std::vector<PoseGraphEdge> graph_edges;  // their pose-graph edges (j_from_i, information; scan indices)
  int64_t pairs_tried = 0;                 // candidate pairs registered in the first round
  int64_t icp_runs = 0;                    // pair registrations over all rounds
  int64_t icp_iterations = 0;              // their ICP iterations
  int rounds = 0;                          // match-and-solve rounds run
  bool converged = false;                  // the last round moved no pose more than the stop thresholds
  double last_max_translation_m = 0.0;     // largest pose change of the last round, m
  double last_max_rotation_deg = 0.0;      // deg
};

// initial_world_from_scan: one pose per scan (re-expressed so that the first is the identity).
ScanRelaxationResult RelaxScans(const std::vector<RegistrationCloud>& scans,
                                const std::vector<Rigid3d>& initial_world_from_scan,
                                const ScanRelaxationOptions& options);

enum class ScanSequenceMode : uint8_t { kPairwise = 0, kMetascan = 1 };
Choices<ScanSequenceMode> ScanSequenceModeChoices();  // "pairwise" | "metascan"

struct ScanSequenceOptions {
  ScanSequenceMode mode = ScanSequenceMode::kMetascan;
  IcpOptions icp;                    // sequential ICP (metascan: icp.cloud.voxel_size_m thins the union)
  bool global_initial = false;       // without odometry: initial guess by global registration to the predecessor
  GlobalRegistrationOptions global;  // used when global_initial
  bool relax = true;                 // global relaxation after the sequential pass
  ScanRelaxationOptions relaxation;
  void Check() const;  // ConfigError naming "scan_sequence.<field>" or the nested sections' keys
};

struct ScanSequenceResult {
  std::vector<Rigid3d> world_from_scan;             // final (relaxed when relax), first = identity
  std::vector<Rigid3d> sequential_world_from_scan;  // after the sequential pass
  std::vector<IcpResult> sequential_icp;            // per scan (the first: default), the sequential ICP
  std::vector<std::string> initial_guess;           // per scan: "world" | "odometry" | "global" | "previous"
  ScanRelaxationResult relaxation;                  // when relax
};

// odometry_world_from_scan: empty (no odometry) or one pose per scan (any world frame).
ScanSequenceResult RegisterScanSequence(const std::vector<RegistrationCloud>& scans,
                                        const std::vector<Rigid3d>& odometry_world_from_scan,
                                        const ScanSequenceOptions& options);

template <class V> void Visit(V& v, ScanRelaxationOptions& o) {
  v.Section("icp", o.icp, "the pair ICP");
  v("min_overlap", o.min_overlap, "", "a pair is an edge when its ICP fitness is at least this", Range(1e-9, 1));
  v("max_pair_distance_m", o.max_pair_distance_m, "m", "only pairs whose sensors are closer (0 = all)", Min(0));
  v("max_neighbours", o.max_neighbours, "", "each scan tries its this many nearest scans at most (0 = all)", Min(0));
  v("max_rounds", o.max_rounds, "", "match-and-solve rounds at most", Min(1));
  v("stop_translation_m", o.stop_translation_m, "m", "stop when no pose moved more", Positive());
  v("stop_rotation_deg", o.stop_rotation_deg, "deg", "stop when no pose turned more", Positive());
  v.Section("pose_graph", o.pose_graph, "the pose-graph solve");
}

template <class V> void Visit(V& v, ScanSequenceOptions& o) {
  v("mode", o.mode, "", "sequential registration", ScanSequenceModeChoices());
  v.Section("icp", o.icp, "the sequential ICP");
  v("global_initial", o.global_initial, "", "initial guess by global registration when there is no odometry");
  v.Section("global", o.global, "global registration");
  v("relax", o.relax, "", "global relaxation after the sequential pass");
  v.Section("relaxation", o.relaxation, "global relaxation");
}

}  // namespace recon
