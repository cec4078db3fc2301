// Edge-information calibration and the refinement check (pipeline/optim/graph_consistency.h), and
// bundle adjustment's relative-pose priors, on synthetic graphs with exact ground truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "pipeline/optim/bundle_adjustment.h"
#include "pipeline/optim/graph_consistency.h"
#include "pipeline/optim/pose_graph.h"

namespace recon {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Cameras moving along x and turning slowly about y; world_from_cam, frame 0 = identity.
std::vector<Rigid3d> Trajectory(int n) {
  std::vector<Rigid3d> gt;
  for (int k = 0; k < n; ++k)
    gt.emplace_back(Eigen::Quaterniond(Eigen::AngleAxisd(0.03 * k, Eigen::Vector3d::UnitY())),
                    Eigen::Vector3d(0.08 * k, 0.01 * std::sin(0.7 * k), 0.02 * k));
  return gt;
}

Matrix6d DiagInformation(double sigma_t, double sigma_r) {
  Matrix6d info = Matrix6d::Zero();
  info.diagonal() << Eigen::Vector3d::Constant(1 / (sigma_t * sigma_t)),
      Eigen::Vector3d::Constant(1 / (sigma_r * sigma_r));
  return info;
}

// Edges k -> k + d for d in 1..max_step, measured with Gaussian noise (sigma_t m, sigma_r rad per
// axis, a left perturbation: exactly the residual of pose_graph.h), information stated as
// `overconfidence` times the true one.
std::vector<PoseGraphEdge> NoisyEdges(const std::vector<Rigid3d>& gt, int max_step, double sigma_t, double sigma_r,
                                      double overconfidence, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<PoseGraphEdge> edges;
  for (size_t k = 0; k < gt.size(); ++k)
    for (int d = 1; d <= max_step && k + d < gt.size(); ++d) {
      const Eigen::Vector3d theta(sigma_r * n(rng), sigma_r * n(rng), sigma_r * n(rng));
      const Eigen::Vector3d rho(sigma_t * n(rng), sigma_t * n(rng), sigma_t * n(rng));
      const Rigid3d noise(Eigen::Quaterniond(Eigen::AngleAxisd(theta.norm(), theta.normalized())), rho);
      PoseGraphEdge e;
      e.i = static_cast<frame_id_t>(k);
      e.j = static_cast<frame_id_t>(k + d);
      e.j_from_i = noise * (gt[k + d].Inverse() * gt[k]);
      e.information = overconfidence * DiagInformation(sigma_t, sigma_r);
      e.kind = PoseGraphEdge::kOdometry;
      edges.push_back(e);
    }
  return edges;
}

// Odometry by chaining the consecutive edges (the pose graph's initial poses).
std::vector<Rigid3d> Chain(const std::vector<PoseGraphEdge>& edges, int n) {
  std::vector<Rigid3d> p(n);
  for (const PoseGraphEdge& e : edges)
    if (e.j == e.i + 1) p[e.j] = p[e.i] * e.j_from_i.Inverse();
  return p;
}

TEST(GraphConsistency, CalibrationRecoversAHundredfoldOverconfidence) {
  const int n = 40;
  const std::vector<Rigid3d> gt = Trajectory(n);
  const std::vector<PoseGraphEdge> edges = NoisyEdges(gt, 3, 0.004, 0.002, 100.0, 7);
  const std::vector<int> cls(edges.size(), 0);
  const PoseGraphResult pg = OptimizePoseGraph(Chain(edges, n), edges);
  const InformationCalibration cal = CalibrateEdgeInformation(edges, cls, {"pairwise"}, pg);
  EXPECT_DOUBLE_EQ(cal.residual_dof, 6.0 * edges.size() - 6.0 * (n - 1));
  ASSERT_TRUE(cal.classes[0].calibrated);
  EXPECT_NEAR(cal.classes[0].scale, 100.0, 15.0);  // 6 * 78 residual dof: a few % sampling error
  const std::vector<PoseGraphEdge> scaled = ScaleInformation(edges, cls, cal);
  const PoseGraphResult pg2 = OptimizePoseGraph(Chain(edges, n), scaled);
  const InformationCalibration after = CalibrateEdgeInformation(scaled, cls, {"pairwise"}, pg2);
  EXPECT_NEAR(after.classes[0].ChiPerDof(), 1.0, 0.02);
}

TEST(GraphConsistency, ChainHasNoRedundancyAndKeepsItsInformation) {
  const int n = 10;
  const std::vector<PoseGraphEdge> edges = NoisyEdges(Trajectory(n), 1, 0.004, 0.002, 100.0, 3);
  const PoseGraphResult pg = OptimizePoseGraph(Chain(edges, n), edges);
  const InformationCalibration cal =
      CalibrateEdgeInformation(edges, std::vector<int>(edges.size(), 0), {"pairwise", "loop_closure"}, pg);
  EXPECT_EQ(cal.residual_dof, 0.0);
  for (const EdgeClassCalibration& c : cal.classes) {
    EXPECT_FALSE(c.calibrated);
    EXPECT_EQ(c.scale, 1.0);
  }
  EXPECT_EQ(cal.classes[0].edges, n - 1);
  EXPECT_EQ(cal.classes[1].edges, 0);
}

TEST(GraphConsistency, Chi2QuantileMatchesTables) {
  EXPECT_NEAR(Chi2Quantile(6, 0.99), 16.812, 0.17);
  EXPECT_NEAR(Chi2Quantile(60, 0.99), 88.379, 0.5);
  EXPECT_NEAR(Chi2Quantile(300, 0.95), 341.395, 1.0);
}

// Landmarks in front of the trajectory, each seen by every frame (exact projections and depths);
// observations of frame `biased_frame` shifted by bias_px in u (a weak, wrong track set).
struct Tracks {
  std::vector<BaFrameObservations> frames;
  std::vector<BaMatchList> matches;
};
Tracks FewTracks(const std::vector<Rigid3d>& gt, int num_points, int biased_frame, double bias_px, uint64_t seed) {
  const Intrinsics K;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(-0.8, 1.2), uy(-0.5, 0.5), uz(2.5, 3.5);
  Tracks t;
  t.frames.resize(gt.size());
  for (int p = 0; p < num_points; ++p) {
    const Eigen::Vector3d X(ux(rng), uy(rng), uz(rng));
    for (size_t f = 0; f < gt.size(); ++f) {
      const Eigen::Vector3d pc = gt[f].Inverse() * X;
      Eigen::Vector2d uv = K.Project(pc);
      if (static_cast<int>(f) == biased_frame) uv.x() += bias_px;
      t.frames[f].keypoints_px.push_back(uv);
      t.frames[f].depth_m.push_back(pc.z());
    }
  }
  for (size_t f = 0; f + 1 < gt.size(); ++f) {
    BaMatchList ml{static_cast<frame_id_t>(f), static_cast<frame_id_t>(f + 1), {}};
    for (int p = 0; p < num_points; ++p) ml.matches.push_back({uint32_t(p), uint32_t(p)});
    t.matches.push_back(ml);
  }
  return t;
}

BundleAdjustmentOptions StructureFirst() {
  BundleAdjustmentOptions o;
  o.structure_first = true;
  return o;
}

std::vector<Rigid3d> Refined(const PoseGraphResult& pg, const BundleAdjustmentResult& ba, int* free_frames) {
  std::vector<Rigid3d> out = pg.world_from_cam;
  *free_frames = -1;
  for (size_t f = 0; f < out.size(); ++f)
    if (ba.optimised[f]) out[f] = ba.world_from_cam[f], ++*free_frames;
  return out;
}

TEST(GraphConsistency, WeakBiasedTracksDoNotBendTheGraph) {
  const int n = 8;
  const double sigma_t = 0.003, sigma_r = 0.0015;
  const std::vector<Rigid3d> gt = Trajectory(n);
  const std::vector<PoseGraphEdge> edges = NoisyEdges(gt, 2, sigma_t, sigma_r, 1.0, 11);
  const PoseGraphResult pg = OptimizePoseGraph(Chain(edges, n), edges);
  const Tracks tracks = FewTracks(gt, 5, 5, 25.0, 5);  // 5 tracks; frame 5's keypoints 25 px off
  const Intrinsics K;

  // Without priors the tracks pull frame 5 far off (the check sees it); with them it stays put.
  int free_frames = 0;
  const BundleAdjustmentResult free_ba =
      RunBundleAdjustment(K, pg.world_from_cam, tracks.frames, tracks.matches, StructureFirst());
  const std::vector<Rigid3d> free_poses = Refined(pg, free_ba, &free_frames);
  const RefinementCheck free_check = CheckRefinement(edges, pg, free_poses, free_frames, free_ba);
  EXPECT_FALSE(free_check.accepted) << free_check.reason;
  EXPECT_GT((free_poses[5].translation - gt[5].translation).norm(), 5 * sigma_t);

  const BundleAdjustmentResult ba =
      RunBundleAdjustment(K, pg.world_from_cam, tracks.frames, tracks.matches, StructureFirst(), edges);
  EXPECT_EQ(ba.num_pose_priors, static_cast<int>(edges.size()));
  const std::vector<Rigid3d> poses = Refined(pg, ba, &free_frames);
  EXPECT_EQ(free_frames, n - 1);
  const RefinementCheck check = CheckRefinement(edges, pg, poses, free_frames, ba);
  EXPECT_LE(check.edge_chi2_refined - check.edge_chi2_graph, check.bound) << check.reason;
  EXPECT_NEAR(ba.prior_chi2_after, check.edge_chi2_refined, 1e-6 * check.edge_chi2_refined);
  // Against the ground truth: every frame stays within 3 sigma (per axis, of one edge) of where
  // the pose graph put it, and no frame ends farther from the truth than the graph's error plus that.
  for (int f = 1; f < n; ++f) {
    const double moved = (poses[f].translation - pg.world_from_cam[f].translation).norm();
    EXPECT_LE(moved, 3 * sigma_t * std::sqrt(3.0)) << "frame " << f;
    EXPECT_LE((poses[f].translation - gt[f].translation).norm(),
              (pg.world_from_cam[f].translation - gt[f].translation).norm() + 3 * sigma_t * std::sqrt(3.0));
  }
}

TEST(GraphConsistency, ConsistentTracksAreKept) {
  const int n = 8;
  const std::vector<Rigid3d> gt = Trajectory(n);
  const std::vector<PoseGraphEdge> edges = NoisyEdges(gt, 2, 0.003, 0.0015, 1.0, 13);
  const PoseGraphResult pg = OptimizePoseGraph(Chain(edges, n), edges);
  const Tracks tracks = FewTracks(gt, 60, -1, 0.0, 9);  // many exact tracks
  const BundleAdjustmentResult ba =
      RunBundleAdjustment(Intrinsics(), pg.world_from_cam, tracks.frames, tracks.matches, StructureFirst(), edges);
  int free_frames = 0;
  const std::vector<Rigid3d> poses = Refined(pg, ba, &free_frames);
  const RefinementCheck check = CheckRefinement(edges, pg, poses, free_frames, ba);
  EXPECT_TRUE(check.accepted) << check.reason;
  double err_pg = 0, err_ba = 0;
  for (int f = 1; f < n; ++f) {
    err_pg += (pg.world_from_cam[f].translation - gt[f].translation).squaredNorm();
    err_ba += (poses[f].translation - gt[f].translation).squaredNorm();
  }
  EXPECT_LT(err_ba, err_pg);  // the exact tracks improve on the noisy graph
}

// A bend: the frames after a cut moved rigidly by 6.5 sigma (what biased tracks in one part of a
// session do). Only the few edges across the cut see it, so the summed increase stays under the
// chi2(6 m) bound, but those edges contradict it far beyond noise: the per-edge test rejects it.
// A move of the same summed size spread as noise over every frame is still kept.
TEST(GraphConsistency, ConcentratedBendUnderTheSummedBoundIsRejected) {
  const int n = 40, cut = 30;
  const double sigma_t = 0.003, sigma_r = 0.0015;
  const std::vector<Rigid3d> gt = Trajectory(n);
  const std::vector<PoseGraphEdge> edges = NoisyEdges(gt, 3, sigma_t, sigma_r, 1.0, 21);
  const PoseGraphResult pg = OptimizePoseGraph(Chain(edges, n), edges);
  BundleAdjustmentResult ba;  // the refinement's own cost fell, as BA's does
  ba.observation_cost_fixed_poses = 100.0;
  ba.observation_cost_after = 90.0;

  std::vector<Rigid3d> bent = pg.world_from_cam;
  for (int f = cut; f < n; ++f) bent[f].translation += Eigen::Vector3d(6.5 * sigma_t, 0, 0);
  const RefinementCheck check = CheckRefinement(edges, pg, bent, n - 1, ba);
  EXPECT_LE(check.edge_chi2_refined - check.edge_chi2_graph, check.bound) << check.reason;  // the sum passes
  EXPECT_GT(check.edges_beyond, 0) << check.reason;
  EXPECT_FALSE(check.accepted) << check.reason;
  EXPECT_GE(check.worst_edge_i, cut - 3);
  EXPECT_LT(check.worst_edge_i, cut);
  EXPECT_GE(check.worst_edge_j, cut);
  double err_pg = 0, err_bent = 0;  // and it was worse against the truth
  for (int f = 1; f < n; ++f) {
    err_pg += (pg.world_from_cam[f].translation - gt[f].translation).squaredNorm();
    err_bent += (bent[f].translation - gt[f].translation).squaredNorm();
  }
  EXPECT_GT(err_bent, err_pg);

  std::mt19937_64 rng(4);
  std::normal_distribution<double> nd(0.0, 0.3 * sigma_t);
  std::vector<Rigid3d> jittered = pg.world_from_cam;
  for (int f = 1; f < n; ++f) jittered[f].translation += Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
  const RefinementCheck spread = CheckRefinement(edges, pg, jittered, n - 1, ba);
  EXPECT_EQ(spread.edges_beyond, 0) << spread.reason;
  EXPECT_TRUE(spread.accepted) << spread.reason;
}

TEST(GraphConsistency, PriorBundleAdjustmentIsBitIdenticalWithOneAndTwoThreads) {
  const int n = 8;
  const std::vector<Rigid3d> gt = Trajectory(n);
  const std::vector<PoseGraphEdge> edges = NoisyEdges(gt, 2, 0.003, 0.0015, 1.0, 17);
  const PoseGraphResult pg = OptimizePoseGraph(Chain(edges, n), edges);
  const Tracks tracks = FewTracks(gt, 30, 3, 4.0, 19);
  BundleAdjustmentOptions one = StructureFirst(), two = StructureFirst();
  one.num_threads = 1;
  two.num_threads = 2;
  const BundleAdjustmentResult a =
      RunBundleAdjustment(Intrinsics(), pg.world_from_cam, tracks.frames, tracks.matches, one, edges);
  const BundleAdjustmentResult b =
      RunBundleAdjustment(Intrinsics(), pg.world_from_cam, tracks.frames, tracks.matches, two, edges);
  ASSERT_EQ(a.world_from_cam.size(), b.world_from_cam.size());
  for (size_t f = 0; f < a.world_from_cam.size(); ++f) {
    EXPECT_EQ(0, std::memcmp(a.world_from_cam[f].translation.data(), b.world_from_cam[f].translation.data(),
                             3 * sizeof(double)));
    EXPECT_EQ(0, std::memcmp(a.world_from_cam[f].rotation.coeffs().data(), b.world_from_cam[f].rotation.coeffs().data(),
                             4 * sizeof(double)));
  }
  EXPECT_GT(a.num_pose_priors, 0);
}

}  // namespace
}  // namespace recon
