#include "stages/refine_bundle/laser_loops.h"

#include <fmt/format.h>

#include <cmath>

#include "pipeline/core/error.h"
#include "pipeline/core/seed.h"
#include "pipeline/retrieval/place_db.h"
#include "pipeline/stage/parallel.h"
#include "stages/extract_frames/laser_place_scene.h"

namespace recon {

void LaserLoopOptions::Check() const {
  const std::string k = "stages.refine_bundle.laser.loops.";
  PlaceRankingFromString(ranking, k + "ranking");
  if (min_separation_frames < 1) throw ConfigError("must be >= 1", k + "min_separation_frames");
  if (max_candidates < 1) throw ConfigError("must be >= 1", k + "max_candidates");
  if (max_keypoints < 4) throw ConfigError("must be >= 4", k + "max_keypoints");
  if (!(min_fitness > 0 && min_fitness <= 1)) throw ConfigError("must be in (0, 1]", k + "min_fitness");
}

std::vector<LaserLoop> FindLaserLoops(const std::string& frames_dir, const FrameIndex& index,
                                      const std::vector<int>& frames, const std::string& session,
                                      const LaserLoopOptions& o, const IcpOptions& coarse_icp,
                                      const IcpOptions& fine_icp, double voxel_size_m, uint64_t seed) {
  PlaceDbOptions po;
  po.ranking = o.ranking;
  po.max_candidates = o.max_candidates;
  po.max_keypoints = o.max_keypoints;
  po.Check();
  const int n = static_cast<int>(frames.size());
  std::vector<PlaceScene> scenes(n);
  ParallelForEach(
      n, [&](int k) { scenes[k] = LaserPlaceScene(frames_dir, index, index.frames[frames[k]], po, session); },
      frames_dir);
  const std::vector<PlaceLoop> place = PlaceLoopCandidates(scenes, po, o.min_separation_frames, MixSeed64(seed));
  std::vector<LaserLoop> loops(place.size());
  ParallelForEach(
      static_cast<int>(place.size()),
      [&](int k) {
        LaserLoop& L = loops[k];
        L.i = static_cast<frame_id_t>(frames[place[k].match]);
        L.j = static_cast<frame_id_t>(frames[place[k].query]);
        L.score_s = place[k].score_s;
        // match_from_query maps query (j) points into the match (i): j_from_i is its inverse.
        L.place_j_from_i = place[k].match_from_query.Inverse();
        const RegistrationCloud ci = ReadLaserCloud(frames_dir, index, index.frames[L.i], voxel_size_m);
        const RegistrationCloud cj = ReadLaserCloud(frames_dir, index, index.frames[L.j], voxel_size_m);
        const IcpResult coarse = RefineIcp(ci, cj, L.place_j_from_i, coarse_icp);
        L.icp = RefineIcp(ci, cj, coarse.target_from_source, fine_icp);
        L.accepted = L.icp.status != "failed" && L.icp.status != "too_few_points" && L.icp.num_inliers >= 3 &&
                     L.icp.fitness >= o.min_fitness;
        L.edge.i = L.i;
        L.edge.j = L.j;
        L.edge.j_from_i = L.icp.target_from_source;
        L.edge.information = L.icp.information;
        L.edge.kind = PoseGraphEdge::kLoop;
      },
      frames_dir);
  return loops;
}

std::string FormatLaserLoopsTsv(const std::vector<LaserLoop>& loops, const FrameIndex& index) {
  std::string t =
      "# query\tcandidate\tscore\ticp_status\ticp_fitness\ticp_inlier_rmse_m\tplace_to_icp_m\tplace_to_icp_deg\t"
      "decision\tref_error_m\tref_error_deg\n";
  for (const LaserLoop& L : loops) {
    const Rigid3d d = L.place_j_from_i.Inverse() * L.icp.target_from_source;
    t += fmt::format("{}\t{}\t{:.4f}\t{}\t{:.4f}\t{:.4f}\t{:.4f}\t{:.3f}\t{}", L.j, L.i, L.score_s, L.icp.status,
                     L.icp.fitness, L.icp.inlier_rmse_m, d.translation.norm(), d.AngleRad() * 180 / M_PI,
                     L.accepted ? "accept" : "reject");
    const FrameEntry& ei = index.frames[L.i];
    const FrameEntry& ej = index.frames[L.j];
    if (ei.has_pose && ej.has_pose) {
      const Rigid3d err = (ej.world_from_cam.Inverse() * ei.world_from_cam).Inverse() * L.edge.j_from_i;
      t += fmt::format("\t{:.4f}\t{:.3f}\n", err.translation.norm(), err.AngleRad() * 180 / M_PI);
    } else {
      t += "\t-\t-\n";
    }
  }
  return t;
}

}  // namespace recon
