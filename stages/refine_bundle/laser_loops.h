// Loop closures of a laser session (stages.refine_bundle.laser.loops): every scan a query against
// the session's scans at least min_separation_frames earlier in the place database of seed 004
// (pipeline/retrieval/place_db.h PlaceLoopCandidates: Area or Scan Context ranking, SURF on the
// bearing-angle images, quadruple RANSAC + GOODSAC, score S >= 0.5, the first accepted candidate
// per query). The place transform does not depend on the odometry, so it closes loops the
// odometry has drifted away from. Each loop is refined by the stage's own ICP on the two scans'
// clouds (laser.metascan_icp's radius, then laser.relaxation.icp's) and kept when the fine ICP's
// fitness is at least min_fitness; kept loops are pose-graph edges (kind kLoop, j_from_i, the ICP's
// information; frame ids) that join the graph before the relaxation (see refine_bundle.h).
// Determinism: the RANSAC seeds come from the job seed and the scan positions; scenes are built in
// parallel into fixed slots.
#pragma once

#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/types.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/optim/pose_graph.h"
#include "pipeline/registration/icp.h"

namespace recon {

struct LaserLoopOptions {
  bool enabled = true;
  // Scan Context by default: its recall@1 on the synthetic rooms with people is 100 % where Area's
  // is 27-47 % (benchmarks/accuracy/results/2026-12-18-places.md).
  std::string ranking = "scan_context";  // area | scan_context
  int min_separation_frames = 10;        // frames: a candidate lies at least this far back; >= 1
  int max_candidates = 10;               // candidates verified per query at most; >= 1
  int max_keypoints = 500;               // SURF features per scan's bearing-angle image; >= 4
  double min_fitness = 0.3;              // the refined loop's ICP fitness at least this; (0, 1]
  void Check() const;                    // ConfigError naming stages.refine_bundle.laser.loops.<field>
};

template <class V> void Visit(V& v, LaserLoopOptions& o) {
  v("enabled", o.enabled, "", "loop closures by place recognition on the scans (seed 004)");
  v("ranking", o.ranking, "", "global feature ranking the scans: area (eq. 6) or scan_context",
    OneOf({"area", "scan_context"}));
  v("min_separation_frames", o.min_separation_frames, "frames", "candidates lie at least this far back", Min(1));
  v("max_candidates", o.max_candidates, "", "candidates verified per query at most", Min(1));
  v("max_keypoints", o.max_keypoints, "", "SURF features per bearing-angle image", Min(4));
  v("min_fitness", o.min_fitness, "", "a loop is kept when its refined ICP fitness is at least this", Range(1e-9, 1));
}

struct LaserLoop {
  frame_id_t i = 0, j = 0;  // matched (earlier) scan, query scan: frame ids
  double score_s = 0.0;     // S of the place verification
  Rigid3d place_j_from_i;   // the place verification's transform
  IcpResult icp;            // the fine ICP from it
  bool accepted = false;    // ICP fitness >= min_fitness
  PoseGraphEdge edge;       // i -> j, kLoop, the ICP's j_from_i and information (when accepted)
};

// frames: the session's frame ids in order (their positions count the separation).
// coarse_icp / fine_icp: the stage's ICP options; voxel_size_m thins the clouds as the stage does.
std::vector<LaserLoop> FindLaserLoops(const std::string& frames_dir, const FrameIndex& index,
                                      const std::vector<int>& frames, const std::string& session,
                                      const LaserLoopOptions& o, const IcpOptions& coarse_icp,
                                      const IcpOptions& fine_icp, double voxel_size_m, uint64_t seed);

// 50_refined/loops.tsv of a laser session: one row per place loop, with its error against the
// reference poses when both scans have one.
std::string FormatLaserLoopsTsv(const std::vector<LaserLoop>& loops, const FrameIndex& index);

}  // namespace recon
