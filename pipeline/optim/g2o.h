// Pose graphs as g2o text (read by g2o, evo's g2o tools, Ceres' pose_graph_3d example, ...).
//
// Lines written:
//   # rgbd-recon pose graph v1                      header (marks the edge-kind comments below)
//   VERTEX_SE3:QUAT id x y z qx qy qz qw           world_from_cam of frame id (translation m,
//                                                  quaternion in x y z w order), id = frame_id_t
//   FIX id                                         the gauge frame (first frame), if any vertex
//   # recon:loop                                   precedes each loop-closure edge
//   EDGE_SE3:QUAT i j x y z qx qy qz qw I11 I12 .. I16 I22 .. I66
// g2o's edge measurement is the pose of j in frame i, i.e. i_from_j = (our j_from_i)^-1, and its
// error is [delta.t ; delta.q.vec()] with delta = i_from_j^-1 * world_from_i^-1 * world_from_j:
// the same delta as ours (pose_graph.h), translation first, then rotation, but the rotation part
// is the quaternion vector (half the angle) where ours is 2 * q.vec() (the angle). So
//   information_g2o = D * information_ours * D,  D = diag(1, 1, 1, 2, 2, 2),
// written as the 21 entries of its upper triangle, row by row. Reading inverts both mappings.
// Numbers are written with 17 significant digits, so a round trip is exact up to the quaternion
// renormalisation and inversion (~1e-16).
//
// Reading: '#' lines are comments; blank lines are skipped; "FIX id" is recorded. Vertex ids may
// be any distinct non-negative integers; they map to dense frame indices in increasing id order
// (vertex_ids[f] is the file id of frame f). Edge kind: kLoop when the edge follows a
// "# recon:loop" line; in files without the rgbd-recon header, kLoop when |j - i| != 1 (by file id).
// Failure behaviour: any other element, a wrong field count, a non-number, a non-finite value, a
// zero quaternion, a duplicate vertex, an edge to an unknown vertex throw
// InputError(path, "line N: ..."); missing file throws InputError. Writes are atomic (io/file_util.h).
// Thread safe (distinct paths).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/optim/pose_graph.h"

namespace recon {

struct G2oGraph {
  std::vector<int64_t> vertex_ids;       // file id of each frame index
  std::vector<Rigid3d> world_from_cam;   // one per vertex, in frame-index order
  std::vector<PoseGraphEdge> edges;      // i, j are frame indices; information in our convention
  std::vector<frame_id_t> fixed_frames;  // frame indices named by FIX lines
};

// What a file carries besides vertices and edges. g2o reads '#' comments and FIX; Ceres'
// pose_graph_3d example (examples/slam/common/read_g2o.h) stops at any line that is neither a
// VERTEX_SE3:QUAT nor an EDGE_SE3:QUAT, so for it both are off (its loops then read back by
// |j - i| != 1).
struct G2oWriteOptions {
  bool header_and_loop_marks = true;  // the header line and "# recon:loop" before each loop edge
  bool fix = true;                    // the FIX line of the gauge frame
};

// Vertex ids are the frame indices 0..n-1; FIX names fixed_frame (skipped if >= n).
std::string FormatG2o(const std::vector<Rigid3d>& world_from_cam, const std::vector<PoseGraphEdge>& edges,
                      frame_id_t fixed_frame = 0, const G2oWriteOptions& options = {});

// The edges as the solve used them, for a file another optimiser re-solves the same way: loop
// edges the solve switched off or pruned (result.active false) are left out, and a switchable
// loop's information is scaled by its final switch weight squared (the switch scales its
// residual). Other edges unchanged. results: one per edge (PoseGraphResult::edges).
std::vector<PoseGraphEdge> EdgesAsSolved(const std::vector<PoseGraphEdge>& edges,
                                         const std::vector<PoseGraphEdgeResult>& results);
void WriteG2o(const std::string& path, const std::vector<Rigid3d>& world_from_cam,
              const std::vector<PoseGraphEdge>& edges, frame_id_t fixed_frame = 0);

// `path` is only used in error messages.
G2oGraph ParseG2o(const std::string& text, const std::string& path);
G2oGraph ReadG2o(const std::string& path);

}  // namespace recon
