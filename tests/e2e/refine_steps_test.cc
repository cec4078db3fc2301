// refine_bundle's steps one at a time (stages/refine_bundle/refine_steps.h): initial poses from
// the odometry by timestamp, the pose graph from align_pairs' edges, and loop edges joining it.
#include "stages/refine_bundle/refine_steps.h"

#include <gtest/gtest.h>

#include "pipeline/core/error.h"

namespace recon {
namespace {

// Five ok frames at 30 Hz (frame 2 failed extraction), poses along x.
FrameIndex Index() {
  FrameIndex index;
  for (int k = 0; k < 6; ++k) {
    FrameEntry e;
    e.id = static_cast<frame_id_t>(k);
    e.timestamp_ns = 1000000000LL + k * 33333333LL;
    e.status = k == 2 ? FrameStatus::kMissingDepth : FrameStatus::kOk;
    index.frames.push_back(e);
  }
  return index;
}

StampedPose At(const FrameIndex& index, int k, double dt_s, double x) {
  Rigid3d p;
  p.translation.x() = x;
  return {index.frames[k].timestamp_ns * 1e-9 + dt_s, p};
}

TEST(RefineSteps, InitialPosesMatchTheOdometryWithinHalfAMillisecond) {
  const FrameIndex index = Index();
  // Out of order; frame 4 is 0.4 ms off (kept), frame 5 1 ms off (dropped); frame 2 failed.
  const std::vector<StampedPose> odo = {At(index, 3, 0, 3.0), At(index, 0, 0, 0.0),    At(index, 1, 0, 1.0),
                                        At(index, 2, 0, 2.0), At(index, 4, 4e-4, 4.0), At(index, 5, 1e-3, 5.0)};
  const InitialPoses p = InitialPosesFromOdometry(index, odo, "odo.tum");
  EXPECT_EQ(p.frames, (std::vector<int>{0, 1, 3, 4}));
  EXPECT_EQ(p.position, (std::vector<int>{0, 1, -1, 2, 3, -1}));
  EXPECT_DOUBLE_EQ(p.world_from_cam[3].translation.x(), 3.0);
  EXPECT_DOUBLE_EQ(p.world_from_cam[4].translation.x(), 4.0);
  EXPECT_THROW(InitialPosesFromOdometry(index, {At(index, 0, 0, 0.0)}, "odo.tum"), InputError);
  EXPECT_THROW(InitialPosesFromOdometry(index, {}, "odo.tum"), InputError);
}

TEST(RefineSteps, GraphFromPairwiseSortsEdgesByKind) {
  const std::vector<int> position = {0, 1, -1, 2, 3, -1};
  auto edge = [](frame_id_t i, frame_id_t j, bool ok) {
    PairEdge e;
    e.pair = {i, j};
    e.ok = ok;
    e.j_from_i.translation.x() = -1.0;
    return e;
  };
  // 1 -> 3 is consecutive in the session (frame 2 has no pose); 0 -> 3 is a window edge.
  const std::vector<PairEdge> pw = {edge(0, 1, true), edge(1, 3, true), edge(3, 4, false), edge(0, 3, true),
                                    edge(1, 2, true), edge(4, 5, true), edge(3, 9, true)};
  const RefineGraph robust = GraphFromPairwise(pw, position, WindowEdges::kRobust);
  ASSERT_EQ(robust.edges.size(), 3u);
  EXPECT_EQ(robust.odometry_edges, 2);
  EXPECT_EQ(robust.window_edges, 1);
  EXPECT_EQ(robust.edges[0].kind, PoseGraphEdge::kOdometry);
  EXPECT_EQ(robust.edges[1].kind, PoseGraphEdge::kOdometry);
  EXPECT_EQ(robust.edges[2].kind, PoseGraphEdge::kLoop);
  EXPECT_EQ(robust.source[2], &pw[3]);
  EXPECT_DOUBLE_EQ(robust.edges[2].j_from_i.translation.x(), -1.0);
  const RefineGraph trusted = GraphFromPairwise(pw, position, WindowEdges::kTrusted);
  EXPECT_EQ(trusted.window_edges, 1);
  EXPECT_EQ(trusted.edges[2].kind, PoseGraphEdge::kOdometry);
}

TEST(RefineSteps, OnlyAcceptedLoopsJoinTheGraph) {
  RefineGraph graph = GraphFromPairwise({}, {0, 1, 2}, WindowEdges::kRobust);
  std::vector<LoopOutcome> loops(3);
  loops[0].pair = {0, 2};
  loops[0].verification.accepted = true;
  loops[0].verification.edge.j_from_i.translation.z() = 0.5;
  loops[1].pair = {1, 2};
  loops[2].pair = {0, 1};
  loops[2].verification.accepted = true;
  AddLoopEdges(&loops, &graph);
  ASSERT_EQ(graph.edges.size(), 2u);
  EXPECT_EQ(loops[0].graph_edge, 0);
  EXPECT_EQ(loops[1].graph_edge, -1);
  EXPECT_EQ(loops[2].graph_edge, 1);
  EXPECT_EQ(graph.edges[0].kind, PoseGraphEdge::kLoop);
  EXPECT_EQ(graph.edges[0].i, 0u);
  EXPECT_EQ(graph.edges[0].j, 2u);
  EXPECT_DOUBLE_EQ(graph.edges[0].j_from_i.translation.z(), 0.5);
  EXPECT_EQ(graph.source[1], nullptr);
}

}  // namespace
}  // namespace recon
