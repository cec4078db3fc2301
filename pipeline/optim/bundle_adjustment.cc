#include "pipeline/optim/bundle_adjustment.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <exception>
#include <limits>
#include <numeric>

#include "pipeline/core/error.h"
#include "pipeline/optim/ceres_solve.h"
#include "pipeline/optim/pose_edge_residual.h"
#include "pipeline/optim/solver_util.h"

namespace recon {
namespace {

// Poses are optimised as cam_from_world (q, t): projecting a landmark is then one rotation.
template <typename T> Eigen::Matrix<T, 3, 1> ToCamera(const T* q, const T* t, const T* x) {
  const Eigen::Map<const Eigen::Quaternion<T>> qm(q);
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> tm(t), xm(x);
  return qm * xm + tm;
}

struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& uv, const Intrinsics& k, double inv_sigma)
      : u(uv.x()), v(uv.y()), fx(k.fx), fy(k.fy), cx(k.cx), cy(k.cy), inv_sigma(inv_sigma) {}
  template <typename T> bool operator()(const T* q, const T* t, const T* x, T* r) const {
    const Eigen::Matrix<T, 3, 1> p = ToCamera(q, t, x);
    if (!(p.z() > T(1e-6))) return false;  // behind the camera: reject the step
    r[0] = (T(fx) * p.x() / p.z() + T(cx) - T(u)) * T(inv_sigma);
    r[1] = (T(fy) * p.y() / p.z() + T(cy) - T(v)) * T(inv_sigma);
    return true;
  }
  double u, v, fx, fy, cx, cy, inv_sigma;
};

// Reprojection and depth of one observation in one residual block of 3: uniform 3-row blocks with
// 3-wide parameter blocks (tangent of q, t, landmark) let Ceres use its fixed-size <3,3,3> Schur
// eliminator instead of the dynamic one (about 2x faster). Without a valid depth the third
// residual is a constant 0.
struct ReprojectionDepthCost {
  ReprojectionDepthCost(const Eigen::Vector2d& uv, const Intrinsics& k, double inv_sigma_px, double depth,
                        double inv_sigma_depth)
      : reprojection(uv, k, inv_sigma_px), depth(depth), inv_sigma_depth(inv_sigma_depth) {}
  template <typename T> bool operator()(const T* q, const T* t, const T* x, T* r) const {
    if (!reprojection(q, t, x, r)) return false;
    r[2] = inv_sigma_depth > 0 ? (ToCamera(q, t, x).z() - T(depth)) * T(inv_sigma_depth) : T(0);
    return true;
  }
  ReprojectionCost reprojection;
  double depth, inv_sigma_depth;  // inv_sigma_depth 0: no depth residual
};

// A relative-pose prior on two cam_from_world poses: the pose graph's residual (pose_edge_residual.h,
// which takes world_from_cam), whitened by the edge's square-root information.
struct PosePriorCost {
  PosePriorCost(const Rigid3d& j_from_i, const Eigen::Matrix<double, 6, 6>& sqrt_info)
      : z_q(j_from_i.rotation), z_t(j_from_i.translation), sqrt_info(sqrt_info) {}
  template <typename T> bool operator()(const T* qi, const T* ti, const T* qj, const T* tj, T* r) const {
    const Eigen::Quaternion<T> wq_i = Eigen::Map<const Eigen::Quaternion<T>>(qi).conjugate();
    const Eigen::Quaternion<T> wq_j = Eigen::Map<const Eigen::Quaternion<T>>(qj).conjugate();
    const Eigen::Matrix<T, 3, 1> wt_i = -(wq_i * Eigen::Map<const Eigen::Matrix<T, 3, 1>>(ti));
    const Eigen::Matrix<T, 3, 1> wt_j = -(wq_j * Eigen::Map<const Eigen::Matrix<T, 3, 1>>(tj));
    Eigen::Matrix<T, 6, 1> e;
    optim_internal::EdgeError(z_q, z_t, wt_i.data(), wq_i.coeffs().data(), wt_j.data(), wq_j.coeffs().data(), e.data());
    Eigen::Matrix<T, 6, 1>::Map(r) = sqrt_info.cast<T>() * e;
    return true;
  }
  Eigen::Quaterniond z_q;
  Eigen::Vector3d z_t;
  Eigen::Matrix<double, 6, 6> sqrt_info;
};

using optim_internal::UnionFind;

struct Obs {
  frame_id_t frame;
  uint32_t kp;
};

}  // namespace

Choices<TrackConflictPolicy> TrackConflictPolicyChoices() {
  return {{"drop", TrackConflictPolicy::kDrop}, {"prune", TrackConflictPolicy::kPrune}};
}

void BundleAdjustmentOptions::Check() const {
  auto num = [](double v) { return std::to_string(v); };
  if (!(pixel_sigma_px > 0))
    throw ConfigError("must be > 0; got " + num(pixel_sigma_px), "bundle_adjustment.pixel_sigma_px");
  if (!(depth_sigma_coeff_per_m >= 0))
    throw ConfigError("must be >= 0; got " + num(depth_sigma_coeff_per_m), "bundle_adjustment.depth_sigma_coeff_per_m");
  if (!(depth_sigma_min_m > 0))
    throw ConfigError("must be > 0; got " + num(depth_sigma_min_m), "bundle_adjustment.depth_sigma_min_m");
  if (!(huber_scale >= 0)) throw ConfigError("must be >= 0; got " + num(huber_scale), "bundle_adjustment.huber_scale");
  if (min_track_length < 2)
    throw ConfigError("must be >= 2; got " + std::to_string(min_track_length), "bundle_adjustment.min_track_length");
  if (!(min_depth_m > 0)) throw ConfigError("must be > 0; got " + num(min_depth_m), "bundle_adjustment.min_depth_m");
  if (max_iterations < 1)
    throw ConfigError("must be >= 1; got " + std::to_string(max_iterations), "bundle_adjustment.max_iterations");
  if (num_threads < 1)
    throw ConfigError("must be >= 1; got " + std::to_string(num_threads), "bundle_adjustment.num_threads");
  if (window_frames < 0)
    throw ConfigError("must be >= 0; got " + std::to_string(window_frames), "bundle_adjustment.window_frames");
  if (window_context_frames < 0)
    throw ConfigError("must be >= 0; got " + std::to_string(window_context_frames),
                      "bundle_adjustment.window_context_frames");
  CheckLinearSolver(linear_solver, BundleAdjustmentLinearSolverChoices(), "bundle_adjustment.linear_solver");
  if (!(function_tolerance > 0))
    throw ConfigError("must be > 0; got " + num(function_tolerance), "bundle_adjustment.function_tolerance");
  if (!(gradient_tolerance > 0))
    throw ConfigError("must be > 0; got " + num(gradient_tolerance), "bundle_adjustment.gradient_tolerance");
  if (!(parameter_tolerance > 0))
    throw ConfigError("must be > 0; got " + num(parameter_tolerance), "bundle_adjustment.parameter_tolerance");
}

namespace {

bool ValidDepth(const std::vector<BaFrameObservations>& frames, const Obs& o) {
  const double d = frames[o.frame].depth_m[o.kp];
  return std::isfinite(d) && d > 0;
}

// Throws InputError for malformed frames; returns the offset of each frame's first keypoint in
// the (frame, keypoint) node numbering (n + 1 entries).
std::vector<size_t> CheckFramesAndNumberNodes(const Intrinsics& K, const std::vector<Rigid3d>& initial,
                                              const std::vector<BaFrameObservations>& frames) {
  const size_t n = initial.size();
  if (frames.size() != n)
    throw InputError("bundle_adjustment.frames",
                     "got " + std::to_string(frames.size()) + " frames for " + std::to_string(n) + " poses");
  if (!(K.fx > 0 && K.fy > 0 && std::isfinite(K.cx) && std::isfinite(K.cy)))
    throw InputError("bundle_adjustment.intrinsics", "fx, fy must be > 0 and cx, cy finite");
  std::vector<size_t> offset(n + 1, 0);
  for (size_t f = 0; f < n; ++f) {
    const BaFrameObservations& fo = frames[f];
    const std::string where = "bundle_adjustment.frames[" + std::to_string(f) + "]";
    if (fo.depth_m.size() != fo.keypoints_px.size())
      throw InputError(where, std::to_string(fo.keypoints_px.size()) + " keypoints but " +
                                  std::to_string(fo.depth_m.size()) + " depths");
    for (size_t k = 0; k < fo.keypoints_px.size(); ++k)
      if (!fo.keypoints_px[k].allFinite()) throw InputError(where, "keypoint " + std::to_string(k) + " is not finite");
    if (!initial[f].translation.allFinite() || !initial[f].rotation.coeffs().allFinite())
      throw InputError(where, "initial pose is not finite");
    offset[f + 1] = offset[f] + fo.keypoints_px.size();
  }
  return offset;
}

// Tracks: union-find over (frame, keypoint) nodes; each track lists its observations by frame.
std::vector<std::vector<Obs>> BuildTracks(const std::vector<BaFrameObservations>& frames,
                                          const std::vector<BaMatchList>& matches, const std::vector<size_t>& offset) {
  const size_t n = frames.size();
  UnionFind uf(offset[n]);
  std::vector<bool> touched(offset[n], false);
  for (size_t mi = 0; mi < matches.size(); ++mi) {
    const BaMatchList& ml = matches[mi];
    const std::string where = "bundle_adjustment.matches[" + std::to_string(mi) + "]";
    if (ml.i >= n || ml.j >= n || ml.i == ml.j)
      throw InputError(where, "frames (" + std::to_string(ml.i) + ", " + std::to_string(ml.j) + ") invalid for " +
                                  std::to_string(n) + " frames");
    const size_t ni = frames[ml.i].keypoints_px.size(), nj = frames[ml.j].keypoints_px.size();
    for (const auto& [a, b] : ml.matches) {
      if (a >= ni || b >= nj)
        throw InputError(where, "match (" + std::to_string(a) + ", " + std::to_string(b) +
                                    ") beyond the keypoint counts (" + std::to_string(ni) + ", " + std::to_string(nj) +
                                    ")");
      const size_t na = offset[ml.i] + a, nb = offset[ml.j] + b;
      touched[na] = touched[nb] = true;
      uf.Union(na, nb);
    }
  }
  // Node index order is (frame, keypoint) order, so every track lists its observations by frame.
  std::vector<int> track_of_root(offset[n], -1);
  std::vector<std::vector<Obs>> raw_tracks;
  frame_id_t f = 0;
  for (size_t node = 0; node < offset[n]; ++node) {
    while (node >= offset[f + 1]) ++f;
    if (!touched[node]) continue;
    const size_t root = uf.Find(node);
    if (track_of_root[root] < 0) {
      track_of_root[root] = static_cast<int>(raw_tracks.size());
      raw_tracks.emplace_back();
    }
    raw_tracks[track_of_root[root]].push_back({f, static_cast<uint32_t>(node - offset[f])});
  }
  return raw_tracks;
}

// Conflicting (conflict_policy), short and depth-less tracks dropped, counted in *stats.
std::vector<std::vector<Obs>> FilterTracks(std::vector<std::vector<Obs>> raw_tracks,
                                           const std::vector<BaFrameObservations>& frames,
                                           const BundleAdjustmentOptions& options, BaTrackStats* stats) {
  stats->num_tracks_built = static_cast<int>(raw_tracks.size());
  std::vector<std::vector<Obs>> tracks;
  tracks.reserve(raw_tracks.size());
  for (std::vector<Obs>& tr : raw_tracks) {
    std::vector<bool> conflict(tr.size(), false);
    bool any_conflict = false;
    for (size_t k = 1; k < tr.size(); ++k)
      if (tr[k].frame == tr[k - 1].frame) conflict[k] = conflict[k - 1] = any_conflict = true;
    if (any_conflict) {
      if (options.conflict_policy == TrackConflictPolicy::kDrop) {
        ++stats->num_dropped_conflict;
        continue;
      }
      std::vector<Obs> kept;
      for (size_t k = 0; k < tr.size(); ++k)
        if (!conflict[k]) kept.push_back(tr[k]);
      if (static_cast<int>(kept.size()) < options.min_track_length) {
        ++stats->num_dropped_conflict;
        continue;
      }
      ++stats->num_pruned_conflict;
      tr.swap(kept);
    }
    if (static_cast<int>(tr.size()) < options.min_track_length) {
      ++stats->num_dropped_short;
      continue;
    }
    bool has_depth = false;
    for (const Obs& o : tr) has_depth = has_depth || ValidDepth(frames, o);
    if (!has_depth) {
      ++stats->num_dropped_no_depth;
      continue;
    }
    tracks.push_back(std::move(tr));
  }
  return tracks;
}

// Landmarks (world frame) at the mean back-projection of their observations with depth, under the
// initial poses; observations nearer than min_depth_m dropped.
struct Landmarks {
  std::vector<Eigen::Vector3d> world;
  std::vector<std::vector<Obs>> obs;
};

Landmarks InitialiseLandmarks(const std::vector<std::vector<Obs>>& tracks, const Intrinsics& K,
                              const std::vector<Rigid3d>& initial, const std::vector<Rigid3d>& cam_from_world,
                              const std::vector<BaFrameObservations>& frames, const BundleAdjustmentOptions& options,
                              BaTrackStats* stats) {
  Landmarks lm;
  for (const std::vector<Obs>& tr : tracks) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int cnt = 0;
    for (const Obs& o : tr) {
      if (!ValidDepth(frames, o)) continue;
      const Eigen::Vector2d& uv = frames[o.frame].keypoints_px[o.kp];
      sum += initial[o.frame] * K.Backproject(uv.x(), uv.y(), frames[o.frame].depth_m[o.kp]);
      ++cnt;
    }
    const Eigen::Vector3d X = sum / cnt;
    std::vector<Obs> kept;
    for (const Obs& o : tr) {
      if ((cam_from_world[o.frame] * X).z() >= options.min_depth_m)
        kept.push_back(o);
      else
        ++stats->num_dropped_observations;
    }
    if (kept.size() < 2) {
      ++stats->num_dropped_short;
      continue;
    }
    lm.world.push_back(X);
    lm.obs.push_back(std::move(kept));
  }
  return lm;
}

// Gauge: the largest set of frames linked by landmarks (per frame: in it); landmarks outside it removed.
std::vector<bool> KeepMainComponent(size_t n, Landmarks* lm) {
  UnionFind fuf(n);
  std::vector<int> frame_obs_count(n, 0);
  for (const std::vector<Obs>& lo : lm->obs)
    for (const Obs& o : lo) {
      fuf.Union(lo.front().frame, o.frame);
      ++frame_obs_count[o.frame];
    }
  size_t main_root = static_cast<size_t>(-1);
  std::vector<size_t> size(n, 0);
  for (size_t f = 0; f < n; ++f)
    if (frame_obs_count[f] > 0) ++size[fuf.Find(f)];
  size_t best = 0;
  for (size_t f = 0; f < n; ++f)
    if (size[f] > best) {
      best = size[f];
      main_root = f;
    }
  std::vector<bool> optimised(n, false);
  for (size_t f = 0; f < n; ++f)
    optimised[f] = main_root != static_cast<size_t>(-1) && frame_obs_count[f] > 0 && fuf.Find(f) == main_root;
  size_t w = 0;
  for (size_t l = 0; l < lm->world.size(); ++l) {
    if (!optimised[lm->obs[l].front().frame]) continue;
    if (w != l) {  // no self-move: it would empty the list
      lm->world[w] = lm->world[l];
      lm->obs[w] = std::move(lm->obs[l]);
    }
    ++w;
  }
  lm->world.resize(w);
  lm->obs.resize(w);
  return optimised;
}

// The solver's parameters in one buffer of a fixed layout: Ceres orders the blocks of an ordering
// group by address, so separate allocations would let the heap layout change the elimination
// order (and the bits).
struct BaParameters {
  std::vector<double> params;
  double* q = nullptr;  // cam_from_world rotation, x y z w, 4 per frame
  double* t = nullptr;  // cam_from_world translation, 3 per frame
  double* x = nullptr;  // landmarks, world frame, 3 each
  BaParameters(const std::vector<Rigid3d>& cam_from_world, const std::vector<Eigen::Vector3d>& landmarks)
      : params(7 * cam_from_world.size() + 3 * landmarks.size()) {
    const size_t n = cam_from_world.size();
    q = params.data();
    t = q + 4 * n;
    x = t + 3 * n;
    for (size_t f = 0; f < n; ++f) {
      Eigen::Vector4d::Map(&q[4 * f]) = cam_from_world[f].rotation.normalized().coeffs();
      Eigen::Vector3d::Map(&t[3 * f]) = cam_from_world[f].translation;
    }
    for (size_t l = 0; l < landmarks.size(); ++l) Eigen::Vector3d::Map(&x[3 * l]) = landmarks[l];
  }
};

// Direct error statistics (no loss, no weights), for the before/after report.
void ErrorRms(const BaParameters& p, const Landmarks& lm, const Intrinsics& K,
              const std::vector<BaFrameObservations>& frames, bool use_depth, double* pix_rmse, double* depth_rmse) {
  double se = 0, sd = 0;
  size_t ne = 0, nd = 0;
  for (size_t l = 0; l < lm.obs.size(); ++l) {
    const Eigen::Vector3d X(&p.x[3 * l]);
    for (const Obs& o : lm.obs[l]) {
      const Eigen::Quaterniond qq(Eigen::Vector4d::Map(&p.q[4 * o.frame]));
      const Eigen::Vector3d pc = qq * X + Eigen::Vector3d(&p.t[3 * o.frame]);
      se += (K.Project(pc) - frames[o.frame].keypoints_px[o.kp]).squaredNorm();
      ++ne;
      if (use_depth && ValidDepth(frames, o)) {
        const double dz = pc.z() - frames[o.frame].depth_m[o.kp];
        sd += dz * dz;
        ++nd;
      }
    }
  }
  *pix_rmse = ne ? std::sqrt(se / ne) : 0.0;
  *depth_rmse = nd ? std::sqrt(sd / nd) : 0.0;
}

// One residual block per observation (header: reprojection, and depth with use_depth_residual);
// fills the result's observation counts.
std::vector<ceres::ResidualBlockId> AddResiduals(const Landmarks& lm, const Intrinsics& K,
                                                 const std::vector<BaFrameObservations>& frames,
                                                 const BundleAdjustmentOptions& options, BaParameters* p,
                                                 ceres::Problem* problem, BundleAdjustmentResult* res) {
  std::vector<ceres::ResidualBlockId> ids;
  const double inv_pix = 1.0 / options.pixel_sigma_px;
  auto loss = [&]() -> ceres::LossFunction* {
    return options.huber_scale > 0 ? new ceres::HuberLoss(options.huber_scale) : nullptr;
  };
  auto depth_inv_sigma = [&](double d) {
    return 1.0 / std::max(options.depth_sigma_min_m, options.depth_sigma_coeff_per_m * d * d);
  };
  for (size_t l = 0; l < lm.obs.size(); ++l) {
    for (const Obs& o : lm.obs[l]) {
      double* qf = &p->q[4 * o.frame];
      double* tf = &p->t[3 * o.frame];
      const Eigen::Vector2d& uv = frames[o.frame].keypoints_px[o.kp];
      const bool valid = ValidDepth(frames, o);
      if (options.use_depth_residual) {
        const double d = valid ? frames[o.frame].depth_m[o.kp] : 0.0;
        const double inv_sigma_d = valid ? depth_inv_sigma(d) : 0.0;
        ids.push_back(problem->AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionDepthCost, 3, 4, 3, 3>(
                                                    new ReprojectionDepthCost(uv, K, inv_pix, d, inv_sigma_d)),
                                                loss(), qf, tf, &p->x[3 * l]));
        if (valid) ++res->num_depth_residuals;
      } else {
        ids.push_back(problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 3>(new ReprojectionCost(uv, K, inv_pix)), loss(),
            qf, tf, &p->x[3 * l]));
      }
      ++res->num_observations;
    }
    res->landmark_num_observations.push_back(static_cast<int>(lm.obs[l].size()));
  }
  res->num_landmarks = static_cast<int>(lm.world.size());
  return ids;
}

// The whole problem's cost (observations with their loss, priors) at the current parameters.
double TotalCost(ceres::Problem* problem) {
  ceres::Problem::EvaluateOptions eo;
  eo.num_threads = 1;
  double cost = 0;
  problem->Evaluate(eo, &cost, nullptr, nullptr, nullptr);
  return cost;
}

// The observations' cost (robust loss applied) at the current parameters.
double ObservationCost(ceres::Problem* problem, const std::vector<ceres::ResidualBlockId>& ids) {
  ceres::Problem::EvaluateOptions eo;
  eo.residual_blocks = ids;
  eo.apply_loss_function = true;
  eo.num_threads = 1;
  double cost = 0;
  problem->Evaluate(eo, &cost, nullptr, nullptr, nullptr);
  return cost;
}

// Throws InputError("bundle_adjustment.pose_priors[k]") for a prior with invalid frames, a
// non-positive-definite information or a non-finite relative pose.
void CheckPosePriors(const std::vector<PoseGraphEdge>& priors, size_t num_frames) {
  for (size_t k = 0; k < priors.size(); ++k) {
    const PoseGraphEdge& e = priors[k];
    const std::string where = "bundle_adjustment.pose_priors[" + std::to_string(k) + "]";
    if (e.i >= num_frames || e.j >= num_frames || e.i == e.j)
      throw InputError(where, "frames (" + std::to_string(e.i) + ", " + std::to_string(e.j) + ") invalid");
    optim_internal::SqrtInformation(e.information, where);
    if (!e.j_from_i.translation.allFinite() || !e.j_from_i.rotation.coeffs().allFinite())
      throw InputError(where, "relative pose is not finite");
  }
}

// The (checked) priors between two optimised frames (after the observations, so their pose blocks exist).
void AddPosePriors(const std::vector<PoseGraphEdge>& priors, BaParameters* p, ceres::Problem* problem,
                   BundleAdjustmentResult* res) {
  for (const PoseGraphEdge& e : priors) {
    if (!res->optimised[e.i] || !res->optimised[e.j]) continue;
    const Eigen::Matrix<double, 6, 6> sqrt_info = optim_internal::SqrtInformation(e.information, "pose prior");
    problem->AddResidualBlock(
        new ceres::AutoDiffCostFunction<PosePriorCost, 6, 4, 3, 4, 3>(new PosePriorCost(e.j_from_i, sqrt_info)),
        nullptr, &p->q[4 * e.i], &p->t[3 * e.i], &p->q[4 * e.j], &p->t[3 * e.j]);
    ++res->num_pose_priors;
  }
}

// Sum of the priors' chi2 between optimised frames at the given world_from_cam poses.
double PriorChi2(const std::vector<PoseGraphEdge>& priors, const std::vector<Rigid3d>& world_from_cam,
                 const std::vector<bool>& optimised) {
  double sum = 0;
  for (const PoseGraphEdge& e : priors)
    if (optimised[e.i] && optimised[e.j]) sum += PoseGraphEdgeChi2(e, world_from_cam[e.i], world_from_cam[e.j]);
  return sum;
}

// The structure-only solve: with every pose held, the landmarks are independent 3-parameter
// problems, so each is solved alone (Levenberg-Marquardt on its own observations, the same
// residuals and Huber loss as the joint problem) instead of in one Ceres problem whose single
// trust region has to suit all landmarks at once. Landmarks in parallel, each solved serially:
// bit-identical for any thread count. Returns the summed iterations.
constexpr int kLandmarkMaxIterations = 50;  // per landmark: cheap (3 x 3), so not cut by max_iterations

struct LandmarkResidual {
  Eigen::Vector3d r;
  Eigen::Matrix3d J;  // d r / d X (rows: u, v, depth; the depth row 0 without a depth residual)
};

bool EvaluateObservation(const BaParameters& p, const Obs& o, const Eigen::Vector3d& X, const Intrinsics& K,
                         const std::vector<BaFrameObservations>& frames, const BundleAdjustmentOptions& options,
                         LandmarkResidual* out) {
  const Eigen::Quaterniond q(Eigen::Vector4d::Map(&p.q[4 * o.frame]));
  const Eigen::Matrix3d R = q.toRotationMatrix();
  const Eigen::Vector3d pc = R * X + Eigen::Vector3d(&p.t[3 * o.frame]);
  if (!(pc.z() > 1e-6)) return false;  // as the joint problem's cost: behind the camera
  const Eigen::Vector2d& uv = frames[o.frame].keypoints_px[o.kp];
  const double inv_pix = 1.0 / options.pixel_sigma_px, iz = 1.0 / pc.z();
  Eigen::Matrix3d dr_dp = Eigen::Matrix3d::Zero();
  out->r.x() = (K.fx * pc.x() * iz + K.cx - uv.x()) * inv_pix;
  out->r.y() = (K.fy * pc.y() * iz + K.cy - uv.y()) * inv_pix;
  dr_dp(0, 0) = K.fx * iz * inv_pix;
  dr_dp(0, 2) = -K.fx * pc.x() * iz * iz * inv_pix;
  dr_dp(1, 1) = K.fy * iz * inv_pix;
  dr_dp(1, 2) = -K.fy * pc.y() * iz * iz * inv_pix;
  out->r.z() = 0;
  if (options.use_depth_residual && ValidDepth(frames, o)) {
    const double d = frames[o.frame].depth_m[o.kp];
    const double isd = 1.0 / std::max(options.depth_sigma_min_m, options.depth_sigma_coeff_per_m * d * d);
    out->r.z() = (pc.z() - d) * isd;
    dr_dp(2, 2) = isd;
  }
  out->J = dr_dp * R;
  return true;
}

// Ceres' HuberLoss(a) on s = |r|^2: rho(s) = s (s <= a^2), 2 a sqrt(s) - a^2 beyond; cost 0.5 rho.
double HuberRho(double s, double a) { return a <= 0 || s <= a * a ? s : 2 * a * std::sqrt(s) - a * a; }

int RefineLandmarksAtFixedPoses(const Intrinsics& K, const std::vector<BaFrameObservations>& frames,
                                const BundleAdjustmentOptions& options, const Landmarks& lm, BaParameters* p) {
  const long num = static_cast<long>(lm.obs.size());
  const double a = options.huber_scale;
  long iterations = 0;
#pragma omp parallel for schedule(dynamic, 256) reduction(+ : iterations)
  for (long l = 0; l < num; ++l) {
    const std::vector<Obs>& obs = lm.obs[l];
    Eigen::Vector3d X(&p->x[3 * l]);
    // Cost, gradient and Gauss-Newton matrix of the landmark at Y (IRLS weights rho'(s)); false
    // when an observation falls behind its camera.
    auto evaluate = [&](const Eigen::Vector3d& Y, double* cost, Eigen::Matrix3d* H, Eigen::Vector3d* g) {
      *cost = 0;
      if (H) H->setZero(), g->setZero();
      LandmarkResidual e;
      for (const Obs& o : obs) {
        if (!EvaluateObservation(*p, o, Y, K, frames, options, &e)) return false;
        const double s = e.r.squaredNorm();
        *cost += 0.5 * HuberRho(s, a);
        if (H) {
          const double w = a <= 0 || s <= a * a ? 1.0 : a / std::sqrt(s);
          *H += w * e.J.transpose() * e.J;
          *g += w * e.J.transpose() * e.r;
        }
      }
      return true;
    };
    double cost = 0, lambda = 1e-4;
    Eigen::Matrix3d H;
    Eigen::Vector3d g;
    if (!evaluate(X, &cost, &H, &g)) continue;  // cannot happen: InitialiseLandmarks kept z >= min_depth_m
    int it = 0;
    while (it < kLandmarkMaxIterations) {
      ++it;
      Eigen::Matrix3d A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12);
      const Eigen::Vector3d dx = -A.ldlt().solve(g);
      const Eigen::Vector3d Y = X + dx;
      double new_cost = 0;
      if (!dx.allFinite() || !evaluate(Y, &new_cost, nullptr, nullptr) || !(new_cost < cost)) {
        lambda *= 10;
        if (lambda > 1e16) break;
        continue;
      }
      const double change = cost - new_cost;
      X = Y;
      cost = new_cost;
      lambda = std::max(lambda * 0.1, 1e-12);
      if (change <= options.function_tolerance * (cost + change) ||
          dx.norm() <= options.parameter_tolerance * (X.norm() + options.parameter_tolerance))
        break;
      evaluate(X, &cost, &H, &g);
      if (g.lpNorm<Eigen::Infinity>() <= options.gradient_tolerance) break;
    }
    iterations += it;
    Eigen::Vector3d::Map(&p->x[3 * l]) = X;
  }
  return static_cast<int>(std::min<long>(iterations, std::numeric_limits<int>::max()));
}

// Quaternion manifolds on the optimised frames' rotations.
void SetPoseManifolds(const std::vector<bool>& optimised, BaParameters* p, ceres::Problem* problem) {
  for (size_t f = 0; f < optimised.size(); ++f)
    if (optimised[f]) problem->SetManifold(&p->q[4 * f], new ceres::EigenQuaternionManifold);
}

// Landmarks eliminated first, the optimised frames' poses free but the held ones' (the anchor and
// the constant frames); Levenberg-Marquardt.
void Solve(const BundleAdjustmentOptions& options, size_t num_landmarks, const std::vector<bool>& held, BaParameters* p,
           ceres::Problem* problem, BundleAdjustmentResult* res) {
  const size_t n = res->optimised.size();
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (size_t l = 0; l < num_landmarks; ++l) ordering->AddElementToGroup(&p->x[3 * l], 0);
  for (size_t f = 0; f < n; ++f) {
    if (!res->optimised[f]) continue;
    ordering->AddElementToGroup(&p->q[4 * f], 1);
    ordering->AddElementToGroup(&p->t[3 * f], 1);
    if (held[f]) {
      problem->SetParameterBlockConstant(&p->q[4 * f]);
      problem->SetParameterBlockConstant(&p->t[3 * f]);
    }
  }

  // Multi-threaded Schur elimination adds the landmark chunks into the reduced camera matrix in
  // scheduling order (ceres_solve.h: one thread unless allowed).
  ceres::Solver::Options so = optim_internal::LevenbergMarquardtOptions(options);
  if (ceres::IsSchurType(so.linear_solver_type)) so.linear_solver_ordering = ordering;
  if (so.linear_solver_type == ceres::ITERATIVE_SCHUR) so.preconditioner_type = ceres::SCHUR_JACOBI;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem, &summary);
  res->iterations += static_cast<int>(summary.iterations.size());
  res->final_cost = summary.final_cost;
  res->converged = summary.termination_type == ceres::CONVERGENCE;
  res->brief_report += (res->brief_report.empty() ? "" : "\n") + summary.BriefReport();
  res->full_report += (res->full_report.empty() ? "" : "\n# joint solve\n") + summary.FullReport();
}

}  // namespace

namespace {

// One adjustment over all frames; frames with constant[f] (when given) are held at their initial
// pose and give the gauge when the optimised component holds one, else its first frame is held.
BundleAdjustmentResult SolveFrames(const Intrinsics& K, const std::vector<Rigid3d>& initial,
                                   const std::vector<BaFrameObservations>& frames,
                                   const std::vector<BaMatchList>& matches, const BundleAdjustmentOptions& options,
                                   const std::vector<PoseGraphEdge>& pose_priors, const std::vector<bool>& constant) {
  const size_t n = initial.size();
  const std::vector<size_t> offset = CheckFramesAndNumberNodes(K, initial, frames);
  BundleAdjustmentResult res;
  const std::vector<std::vector<Obs>> tracks =
      FilterTracks(BuildTracks(frames, matches, offset), frames, options, &res.tracks);
  std::vector<Rigid3d> cam_from_world(n);
  for (size_t f = 0; f < n; ++f) cam_from_world[f] = initial[f].Inverse();
  Landmarks lm = InitialiseLandmarks(tracks, K, initial, cam_from_world, frames, options, &res.tracks);
  res.optimised = KeepMainComponent(n, &lm);

  BaParameters p(cam_from_world, lm.world);
  ErrorRms(p, lm, K, frames, options.use_depth_residual, &res.reprojection_rmse_before_px, &res.depth_rmse_before_m);
  std::vector<bool> held(n, false);
  bool any_constant = false;
  for (size_t f = 0; f < n && !constant.empty(); ++f)
    if (res.optimised[f] && constant[f]) held[f] = any_constant = true;
  if (!any_constant) {
    size_t anchor = 0;
    while (anchor < n && !res.optimised[anchor]) ++anchor;
    if (anchor < n) held[anchor] = true;
  }
  ceres::Problem problem;
  const std::vector<ceres::ResidualBlockId> obs_ids = AddResiduals(lm, K, frames, options, &p, &problem, &res);
  AddPosePriors(pose_priors, &p, &problem, &res);
  res.prior_chi2_before = PriorChi2(pose_priors, initial, res.optimised);
  if (problem.NumResidualBlocks() > 0) {
    SetPoseManifolds(res.optimised, &p, &problem);
    res.initial_cost = TotalCost(&problem);
    if (options.structure_first && !obs_ids.empty()) {
      const int it = RefineLandmarksAtFixedPoses(K, frames, options, lm, &p);
      res.brief_report = "structure only: " + std::to_string(lm.world.size()) + " landmarks solved alone, " +
                         std::to_string(it) + " iterations in all, cost " + std::to_string(res.initial_cost) + " -> " +
                         std::to_string(TotalCost(&problem));
      res.full_report = "# structure only (landmarks solved alone at the initial poses)\n" + res.brief_report + "\n";
    }
    res.observation_cost_fixed_poses = ObservationCost(&problem, obs_ids);
    ErrorRms(p, lm, K, frames, options.use_depth_residual, &res.reprojection_rmse_fixed_poses_px,
             &res.depth_rmse_fixed_poses_m);
    Solve(options, lm.world.size(), held, &p, &problem, &res);
    res.observation_cost_after = ObservationCost(&problem, obs_ids);
  } else {
    res.converged = true;
    res.brief_report = "no residuals: nothing to optimise";
  }
  ErrorRms(p, lm, K, frames, options.use_depth_residual, &res.reprojection_rmse_after_px, &res.depth_rmse_after_m);

  res.world_from_cam = initial;
  for (size_t f = 0; f < n; ++f) {
    if (!res.optimised[f] || held[f]) continue;  // held frames keep their initial pose bit-exact
    const Rigid3d cw(Eigen::Quaterniond(Eigen::Map<const Eigen::Vector4d>(&p.q[4 * f])),
                     Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(&p.t[3 * f])));
    res.world_from_cam[f] = cw.Inverse();
  }
  res.prior_chi2_after = PriorChi2(pose_priors, res.world_from_cam, res.optimised);
  res.landmarks_world.resize(lm.world.size());
  for (size_t l = 0; l < lm.world.size(); ++l) res.landmarks_world[l] = Eigen::Vector3d(&p.x[3 * l]);
  return res;
}

// The windows: runs of window_frames consecutive frames with keypoints (frame id order); the last
// run takes a short remainder (< window_frames / 2) rather than leaving it alone.
std::vector<std::pair<size_t, size_t>> Windows(const std::vector<size_t>& with_keypoints, int window_frames) {
  std::vector<std::pair<size_t, size_t>> w;  // [begin, end) into with_keypoints
  const size_t m = with_keypoints.size(), W = static_cast<size_t>(window_frames);
  for (size_t b = 0; b < m; b += W) {
    size_t e = std::min(m, b + W);
    if (m - e < W / 2) e = m;
    w.push_back({b, e});
    if (e == m) break;
  }
  return w;
}

// Adds a window's result (its free frames' poses) into the whole-session result.
void MergeWindow(const BundleAdjustmentResult& wr, const std::vector<size_t>& local_to_global, size_t num_free,
                 BundleAdjustmentResult* res, double sums[6]) {
  for (size_t l = 0; l < num_free; ++l) {
    const size_t f = local_to_global[l];
    res->optimised[f] = wr.optimised[l];
    res->world_from_cam[f] = wr.world_from_cam[l];
  }
  res->landmarks_world.insert(res->landmarks_world.end(), wr.landmarks_world.begin(), wr.landmarks_world.end());
  res->landmark_num_observations.insert(res->landmark_num_observations.end(), wr.landmark_num_observations.begin(),
                                        wr.landmark_num_observations.end());
  res->num_landmarks += wr.num_landmarks;
  res->num_observations += wr.num_observations;
  res->num_depth_residuals += wr.num_depth_residuals;
  BaTrackStats& t = res->tracks;
  t.num_tracks_built += wr.tracks.num_tracks_built;
  t.num_dropped_conflict += wr.tracks.num_dropped_conflict;
  t.num_pruned_conflict += wr.tracks.num_pruned_conflict;
  t.num_dropped_short += wr.tracks.num_dropped_short;
  t.num_dropped_no_depth += wr.tracks.num_dropped_no_depth;
  t.num_dropped_observations += wr.tracks.num_dropped_observations;
  const double no = wr.num_observations, nd = wr.num_depth_residuals;
  sums[0] += no * wr.reprojection_rmse_before_px * wr.reprojection_rmse_before_px;
  sums[1] += no * wr.reprojection_rmse_after_px * wr.reprojection_rmse_after_px;
  sums[2] += nd * wr.depth_rmse_before_m * wr.depth_rmse_before_m;
  sums[3] += nd * wr.depth_rmse_after_m * wr.depth_rmse_after_m;
  sums[4] += no * wr.reprojection_rmse_fixed_poses_px * wr.reprojection_rmse_fixed_poses_px;
  sums[5] += nd * wr.depth_rmse_fixed_poses_m * wr.depth_rmse_fixed_poses_m;
  res->observation_cost_fixed_poses += wr.observation_cost_fixed_poses;
  res->observation_cost_after += wr.observation_cost_after;
  res->num_pose_priors += wr.num_pose_priors;
  res->iterations += wr.iterations;
  res->initial_cost += wr.initial_cost;
  res->final_cost += wr.final_cost;
  res->converged = res->converged && wr.converged;
}

}  // namespace

BundleAdjustmentResult RunBundleAdjustment(const Intrinsics& K, const std::vector<Rigid3d>& initial,
                                           const std::vector<BaFrameObservations>& frames,
                                           const std::vector<BaMatchList>& matches,
                                           const BundleAdjustmentOptions& options,
                                           const std::vector<PoseGraphEdge>& pose_priors) {
  options.Check();
  const size_t n = initial.size();
  CheckFramesAndNumberNodes(K, initial, frames);
  CheckPosePriors(pose_priors, n);
  std::vector<size_t> with_kp;
  for (size_t f = 0; f < n; ++f)
    if (!frames[f].keypoints_px.empty()) with_kp.push_back(f);
  const std::vector<std::pair<size_t, size_t>> windows =
      options.window_frames > 0 ? Windows(with_kp, options.window_frames) : std::vector<std::pair<size_t, size_t>>{};
  if (windows.size() <= 1) return SolveFrames(K, initial, frames, matches, options, pose_priors, {});

  // Window w: its frames free (but the first window's first frame, the session's gauge),
  // window_context_frames frames on either side held at their initial pose, the matches with both
  // frames in it. Windows share no free frame, so
  // they are solved independently (in parallel, each on one thread: bit-identical for any count).
  const int nw = static_cast<int>(windows.size());
  const size_t ctx = static_cast<size_t>(options.window_context_frames);
  std::vector<BundleAdjustmentResult> wres(nw);
  std::vector<std::vector<size_t>> wframes(nw);
  std::vector<size_t> wfree(nw);
  std::vector<std::vector<int>> matches_of_window(nw);
  std::vector<int> window_of(n, -1);
  for (int w = 0; w < nw; ++w)
    for (size_t k = windows[w].first; k < windows[w].second; ++k) window_of[with_kp[k]] = w;
  for (size_t mi = 0; mi < matches.size(); ++mi) {  // a match belongs to the windows of its two frames
    const BaMatchList& ml = matches[mi];
    if (ml.i >= n || ml.j >= n || ml.i == ml.j)
      throw InputError("bundle_adjustment.matches[" + std::to_string(mi) + "]",
                       "frames (" + std::to_string(ml.i) + ", " + std::to_string(ml.j) + ") invalid for " +
                           std::to_string(n) + " frames");
    for (int w : {window_of[ml.i], window_of[ml.j]})
      if (w >= 0 && (matches_of_window[w].empty() || matches_of_window[w].back() != static_cast<int>(mi)))
        matches_of_window[w].push_back(static_cast<int>(mi));
  }
  std::exception_ptr error;
#pragma omp parallel for schedule(dynamic, 1)
  for (int w = 0; w < nw; ++w) {
    try {
      const auto [b, e] = windows[w];
      std::vector<size_t>& g = wframes[w];  // local -> global frame: free frames first, then context
      for (size_t k = b; k < e; ++k) g.push_back(with_kp[k]);
      wfree[w] = g.size();
      for (size_t k = b >= ctx ? b - ctx : 0; k < b; ++k) g.push_back(with_kp[k]);
      for (size_t k = e; k < std::min(with_kp.size(), e + ctx); ++k) g.push_back(with_kp[k]);
      std::vector<int> local(n, -1);
      for (size_t l = 0; l < g.size(); ++l) local[g[l]] = static_cast<int>(l);
      std::vector<Rigid3d> init_w(g.size());
      std::vector<BaFrameObservations> frames_w(g.size());
      std::vector<bool> constant(g.size(), false);
      for (size_t l = 0; l < g.size(); ++l) {
        init_w[l] = initial[g[l]];
        frames_w[l] = frames[g[l]];
        constant[l] = l >= wfree[w] || (w == 0 && l == 0);  // the session's first frame stays the gauge
      }
      std::vector<BaMatchList> matches_w;
      for (int mi : matches_of_window[w]) {
        const BaMatchList& ml = matches[mi];
        if (local[ml.i] < 0 || local[ml.j] < 0) continue;
        matches_w.push_back({static_cast<frame_id_t>(local[ml.i]), static_cast<frame_id_t>(local[ml.j]), ml.matches});
      }
      std::vector<PoseGraphEdge> priors_w;  // the priors with both frames in the window or its context
      for (const PoseGraphEdge& e : pose_priors) {
        if (local[e.i] < 0 || local[e.j] < 0) continue;
        PoseGraphEdge le = e;
        le.i = static_cast<frame_id_t>(local[e.i]);
        le.j = static_cast<frame_id_t>(local[e.j]);
        priors_w.push_back(le);
      }
      wres[w] = SolveFrames(K, init_w, frames_w, matches_w, options, priors_w, constant);
    } catch (...) {
#pragma omp critical(bundle_adjustment_window_error)
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);

  BundleAdjustmentResult res;
  res.world_from_cam = initial;
  res.optimised.assign(n, false);
  res.converged = true;
  double sums[6] = {0, 0, 0, 0, 0, 0};
  for (int w = 0; w < nw; ++w) {
    MergeWindow(wres[w], wframes[w], wfree[w], &res, sums);
    res.full_report += "# window " + std::to_string(w) + ": frames " + std::to_string(wframes[w].front()) + "-" +
                       std::to_string(wframes[w][wfree[w] - 1]) + "\n" + wres[w].full_report + "\n";
  }
  res.reprojection_rmse_before_px = res.num_observations ? std::sqrt(sums[0] / res.num_observations) : 0.0;
  res.reprojection_rmse_after_px = res.num_observations ? std::sqrt(sums[1] / res.num_observations) : 0.0;
  res.depth_rmse_before_m = res.num_depth_residuals ? std::sqrt(sums[2] / res.num_depth_residuals) : 0.0;
  res.depth_rmse_after_m = res.num_depth_residuals ? std::sqrt(sums[3] / res.num_depth_residuals) : 0.0;
  res.reprojection_rmse_fixed_poses_px = res.num_observations ? std::sqrt(sums[4] / res.num_observations) : 0.0;
  res.depth_rmse_fixed_poses_m = res.num_depth_residuals ? std::sqrt(sums[5] / res.num_depth_residuals) : 0.0;
  // Over the whole session (windows' contexts overlap, so their sums would count priors twice).
  res.prior_chi2_before = PriorChi2(pose_priors, initial, res.optimised);
  res.prior_chi2_after = PriorChi2(pose_priors, res.world_from_cam, res.optimised);
  res.brief_report = std::to_string(nw) + " windows of " + std::to_string(options.window_frames) + " frames, " +
                     std::to_string(res.iterations) + " iterations in all, cost " + std::to_string(res.initial_cost) +
                     " -> " + std::to_string(res.final_cost);
  return res;
}

}  // namespace recon
