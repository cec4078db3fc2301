// Sequential scan registration and Lu-Milios style global relaxation (see scan_registration.h).
#include "pipeline/optim/scan_registration.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/error.h"
#include "pipeline/correspondence/knn.h"
#include "pipeline/registration/scan_pair.h"

namespace recon {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Poses re-expressed so that the first is the identity (the first scan is the world).
std::vector<Rigid3d> FirstIsWorld(const std::vector<Rigid3d>& poses) {
  std::vector<Rigid3d> out(poses.size());
  if (poses.empty()) return out;
  const Rigid3d first_inv = poses[0].Inverse();
  for (size_t k = 0; k < poses.size(); ++k) out[k] = first_inv * poses[k];
  out[0] = Rigid3d();
  return out;
}

// Axis-aligned bounds of a scan in world coordinates; scans whose bounds (grown by the ICP radius)
// do not meet share no closest points, and their ICP is not run.
struct Bounds {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
  bool Meets(const Bounds& o, double margin) const {
    return ((lo.array() - margin) <= o.hi.array()).all() && ((o.lo.array() - margin) <= hi.array()).all();
  }
};
Bounds WorldBounds(const RegistrationCloud& scan, const Rigid3d& world_from_scan) {
  Bounds b;
  for (const Eigen::Vector3d& p : scan.points) {
    const Eigen::Vector3d q = world_from_scan * p;
    b.lo = b.lo.cwiseMin(q);
    b.hi = b.hi.cwiseMax(q);
  }
  return b;
}

}  // namespace

Choices<ScanSequenceMode> ScanSequenceModeChoices() {
  return {{"pairwise", ScanSequenceMode::kPairwise}, {"metascan", ScanSequenceMode::kMetascan}};
}

void ScanRelaxationOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& rule, double v) {
    throw ConfigError(rule + ", got " + std::to_string(v), "relaxation." + field);
  };
  if (!(min_overlap > 0 && min_overlap <= 1)) fail("min_overlap", "must be in (0, 1]", min_overlap);
  if (!(max_pair_distance_m >= 0)) fail("max_pair_distance_m", "must be >= 0 (m; 0 = all pairs)", max_pair_distance_m);
  if (max_neighbours < 0) fail("max_neighbours", "must be >= 0 (0 = no limit)", max_neighbours);
  if (max_rounds < 1) fail("max_rounds", "must be >= 1", max_rounds);
  if (!(stop_translation_m > 0)) fail("stop_translation_m", "must be > 0 (m)", stop_translation_m);
  if (!(stop_rotation_deg > 0)) fail("stop_rotation_deg", "must be > 0 (deg)", stop_rotation_deg);
  icp.Check();
  pose_graph.Check();
}

void ScanSequenceOptions::Check() const {
  icp.Check();
  if (global_initial) global.Check();
  if (relax) relaxation.Check();
}

namespace {

// The pairs the relaxation tries (scan_registration.h): each scan's nearest scans by sensor position
// at the initial poses (a k-d tree), up to max_neighbours of them that are within max_pair_distance_m
// and whose world bounds meet; i < j, sorted, each pair once.
std::vector<FramePair> CandidatePairs(const std::vector<RegistrationCloud>& scans, const std::vector<Rigid3d>& W,
                                      const ScanRelaxationOptions& o) {
  const int n = int(scans.size());
  std::vector<Bounds> bounds(n);
  for (int k = 0; k < n; ++k) bounds[k] = WorldBounds(scans[k], W[k]);
  auto usable = [&](int i, int j) {
    if (o.max_pair_distance_m > 0 && (W[i].translation - W[j].translation).norm() > o.max_pair_distance_m) return false;
    return bounds[i].Meets(bounds[j], o.icp.max_correspondence_distance_m);
  };
  std::vector<FramePair> pairs;
  if (o.max_neighbours == 0 || o.max_neighbours >= n - 1) {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j)
        if (usable(i, j)) pairs.push_back({frame_id_t(i), frame_id_t(j)});
    return pairs;
  }
  // Scans that fail the tests do not use up the budget: a few times the budget are ranked.
  const int k = std::min(n - 1, 4 * o.max_neighbours);
  std::vector<Eigen::Vector3d> positions(n);
  for (int i = 0; i < n; ++i) positions[i] = W[i].translation;
  std::vector<int> nn;
  NearestNeighbours(positions, k, &nn);
  for (int i = 0; i < n; ++i) {
    int taken = 0;
    for (int m = 0; m < k && taken < o.max_neighbours; ++m) {
      const int j = nn[size_t(i) * k + m];
      if (!usable(i, j)) continue;
      ++taken;
      pairs.push_back({frame_id_t(std::min(i, j)), frame_id_t(std::max(i, j))});
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return pairs;
}

bool Failed(const IcpResult& r) { return r.status == "failed" || r.status == "too_few_points"; }

}  // namespace

ScanRelaxationResult RelaxScans(const std::vector<RegistrationCloud>& scans,
                                const std::vector<Rigid3d>& initial_world_from_scan, const ScanRelaxationOptions& o) {
  o.Check();
  if (initial_world_from_scan.size() != scans.size())
    throw InputError("relaxation", "got " + std::to_string(scans.size()) + " scans and " +
                                       std::to_string(initial_world_from_scan.size()) + " initial poses");
  ScanRelaxationResult r;
  r.world_from_scan = FirstIsWorld(initial_world_from_scan);
  const int n = int(scans.size());
  if (n < 2) {
    r.converged = true;
    return r;
  }
  const std::vector<FramePair> pairs = CandidatePairs(scans, r.world_from_scan, o);
  r.pairs_tried = int64_t(pairs.size());
  // Per pair: still an edge (passed the overlap test in the first round), the ICP's direction (the
  // better-covered scan as source, fixed in the first round) and the last round's result.
  std::vector<char> alive(pairs.size(), 1), reversed(pairs.size(), 0);
  std::vector<IcpResult> edge(pairs.size());
  const std::vector<double> radius = {o.icp.max_correspondence_distance_m};
  for (r.rounds = 1; r.rounds <= o.max_rounds; ++r.rounds) {
    const std::vector<Rigid3d>& W = r.world_from_scan;
    const bool first = r.rounds == 1;
    std::vector<IcpResult> icp(pairs.size());
#pragma omp parallel for schedule(dynamic)
    for (int k = 0; k < int(pairs.size()); ++k) {
      if (!alive[k]) continue;
      const RegistrationCloud& a = scans[pairs[k].i];
      const RegistrationCloud& b = scans[pairs[k].j];
      // Later rounds continue each pair's ICP from its last edge: it is where that ICP stopped, and the
      // moved poses only change which points pair up once the pose graph has spread the errors.
      const Rigid3d guess = first ? W[pairs[k].j].Inverse() * W[pairs[k].i] : edge[k].target_from_source;
      if (first) reversed[k] = BIsBetterCovered(a, b, guess, o.icp);
      icp[k] = RegisterScanPairDirected(a, b, guess, o.icp, radius, reversed[k]).icp;
    }
    for (size_t k = 0; k < pairs.size(); ++k) {
      if (!alive[k]) continue;
      ++r.icp_runs;
      r.icp_iterations += icp[k].iterations;
      if (first) {
        alive[k] = !Failed(icp[k]) && icp[k].num_inliers >= 3 && icp[k].fitness >= o.min_overlap;
        if (alive[k]) edge[k] = icp[k];
      } else if (!Failed(icp[k]) && icp[k].num_inliers >= 3) {
        edge[k] = icp[k];  // a failed re-run keeps the pair's last edge
      }
    }
    std::vector<PoseGraphEdge> edges;
    r.edges.clear();
    for (size_t k = 0; k < pairs.size(); ++k) {
      if (!alive[k]) continue;
      PoseGraphEdge e;
      e.i = pairs[k].i;
      e.j = pairs[k].j;
      e.j_from_i = edge[k].target_from_source;
      e.information = edge[k].information;
      e.kind = PoseGraphEdge::kOdometry;
      edges.push_back(e);
      r.edges.push_back(pairs[k]);
    }
    r.graph_edges = edges;
    if (edges.empty()) {
      r.converged = true;
      break;
    }
    const PoseGraphResult g = OptimizePoseGraph(W, edges, o.pose_graph);
    const std::vector<Rigid3d> next = FirstIsWorld(g.world_from_cam);
    r.last_max_translation_m = 0;
    r.last_max_rotation_deg = 0;
    for (int k = 0; k < n; ++k) {
      const Rigid3d d = W[k].Inverse() * next[k];
      r.last_max_translation_m = std::max(r.last_max_translation_m, (next[k].translation - W[k].translation).norm());
      r.last_max_rotation_deg = std::max(r.last_max_rotation_deg, d.AngleRad() / kDeg);
    }
    r.world_from_scan = next;
    if (r.last_max_translation_m <= o.stop_translation_m && r.last_max_rotation_deg <= o.stop_rotation_deg) {
      r.converged = true;
      break;
    }
  }
  r.rounds = std::min(r.rounds, o.max_rounds);
  return r;
}

ScanSequenceResult RegisterScanSequence(const std::vector<RegistrationCloud>& scans,
                                        const std::vector<Rigid3d>& odometry, const ScanSequenceOptions& o) {
  o.Check();
  if (!odometry.empty() && odometry.size() != scans.size())
    throw InputError("scan sequence", "got " + std::to_string(scans.size()) + " scans and " +
                                          std::to_string(odometry.size()) + " odometry poses");
  ScanSequenceResult r;
  const size_t n = scans.size();
  r.sequential_world_from_scan.assign(n, Rigid3d());
  r.sequential_icp.assign(n, IcpResult());
  r.initial_guess.assign(n, "previous");
  if (n > 0) r.initial_guess[0] = "world";
  std::vector<RegistrationCloud> registered_world;
  if (n > 0 && o.mode == ScanSequenceMode::kMetascan) registered_world.push_back(scans[0]);
  for (size_t k = 1; k < n; ++k) {
    const Rigid3d& prev = r.sequential_world_from_scan[k - 1];
    Rigid3d guess = prev;  // no motion
    if (!odometry.empty()) {
      guess = prev * (odometry[k - 1].Inverse() * odometry[k]);
      r.initial_guess[k] = "odometry";
    } else if (o.global_initial) {
      const GlobalRegistrationResult g = RegisterGlobal(scans[k], scans[k - 1], o.global);
      if (g.success) {
        guess = prev * g.target_from_source;
        r.initial_guess[k] = "global";
      }
    }
    IcpResult icp;
    Rigid3d world_from_k = guess;
    if (o.mode == ScanSequenceMode::kPairwise) {
      icp = RefineIcp(scans[k], scans[k - 1], prev.Inverse() * guess, o.icp);
      world_from_k = prev * icp.target_from_source;
    } else {
      icp = RefineIcpMetascan(scans[k], registered_world, guess, o.icp);
      world_from_k = icp.target_from_source;
    }
    // A failed ICP keeps the initial guess.
    if (icp.status == "failed" || icp.status == "too_few_points" || icp.status == "no_correspondences")
      world_from_k = guess;
    r.sequential_world_from_scan[k] = world_from_k;
    r.sequential_icp[k] = icp;
    if (o.mode == ScanSequenceMode::kMetascan) registered_world.push_back(TransformCloud(scans[k], world_from_k));
  }
  r.world_from_scan = r.sequential_world_from_scan;
  if (o.relax && n > 1) {
    r.relaxation = RelaxScans(scans, r.sequential_world_from_scan, o.relaxation);
    r.world_from_scan = r.relaxation.world_from_scan;
  }
  return r;
}

}  // namespace recon
