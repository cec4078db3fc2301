#include "pipeline/optim/pose_graph.h"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/optim/solver_util.h"

namespace recon {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// delta = j_from_i * (world_from_i)^-1 * world_from_j; r = [delta.t ; 2 delta.q.vec()].
template <typename T>
void EdgeError(const Eigen::Quaterniond& z_q, const Eigen::Vector3d& z_t, const T* ti, const T* qi, const T* tj,
               const T* qj, T* e) {
  const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_i(ti), t_j(tj);
  const Eigen::Map<const Eigen::Quaternion<T>> q_i(qi), q_j(qj);
  const Eigen::Quaternion<T> q_i_inv = q_i.conjugate();
  const Eigen::Quaternion<T> q_ij = q_i_inv * q_j;
  const Eigen::Matrix<T, 3, 1> t_ij = q_i_inv * (t_j - t_i);
  const Eigen::Quaternion<T> zq = z_q.cast<T>();
  Eigen::Quaternion<T> dq = zq * q_ij;
  const Eigen::Matrix<T, 3, 1> dt = zq * t_ij + z_t.cast<T>();
  // q and -q are the same rotation: take the representative with w >= 0 so the error is small.
  const T sign = dq.w() < T(0) ? T(-1) : T(1);
  e[0] = dt.x();
  e[1] = dt.y();
  e[2] = dt.z();
  e[3] = T(2) * sign * dq.x();
  e[4] = T(2) * sign * dq.y();
  e[5] = T(2) * sign * dq.z();
}

struct EdgeCost {
  EdgeCost(const Rigid3d& j_from_i, const Matrix6d& sqrt_info)
      : z_q(j_from_i.rotation), z_t(j_from_i.translation), sqrt_info(sqrt_info) {}
  template <typename T>
  bool operator()(const T* ti, const T* qi, const T* tj, const T* qj, T* residual) const {
    Eigen::Matrix<T, 6, 1> e;
    EdgeError(z_q, z_t, ti, qi, tj, qj, e.data());
    Eigen::Matrix<T, 6, 1>::Map(residual) = sqrt_info.cast<T>() * e;
    return true;
  }
  Eigen::Quaterniond z_q;
  Eigen::Vector3d z_t;
  Matrix6d sqrt_info;
};

// Switchable loop edge: the whitened residual scaled by the switch s (psi(s) = s, as in the paper).
struct SwitchableEdgeCost {
  SwitchableEdgeCost(const Rigid3d& j_from_i, const Matrix6d& sqrt_info) : edge(j_from_i, sqrt_info) {}
  template <typename T>
  bool operator()(const T* ti, const T* qi, const T* tj, const T* qj, const T* s, T* residual) const {
    edge(ti, qi, tj, qj, residual);
    for (int k = 0; k < 6; ++k) residual[k] *= s[0];
    return true;
  }
  EdgeCost edge;
};

struct SwitchPriorCost {
  explicit SwitchPriorCost(double weight) : sqrt_weight(std::sqrt(weight)) {}
  template <typename T>
  bool operator()(const T* s, T* residual) const {
    residual[0] = T(sqrt_weight) * (T(1) - s[0]);
    return true;
  }
  double sqrt_weight;
};

// sqrt_info with sqrt_info^T sqrt_info = information, for symmetric PSD information (eigen-based,
// so singular information, e.g. a plane leaving a direction unconstrained, is allowed).
Matrix6d SqrtInformation(const Matrix6d& info, size_t edge_index) {
  const std::string where = "pose_graph.edges[" + std::to_string(edge_index) + "]";
  if (!info.allFinite()) throw InputError(where, "information matrix has non-finite entries");
  const double scale = std::max(info.cwiseAbs().maxCoeff(), 1e-300);
  if ((info - info.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw InputError(where, "information matrix is not symmetric");
  Eigen::SelfAdjointEigenSolver<Matrix6d> es(0.5 * (info + info.transpose()));
  const Vector6d ev = es.eigenvalues();
  if (ev.minCoeff() < -1e-9 * std::max(ev.maxCoeff(), 0.0) || ev.maxCoeff() <= 0.0) {
    std::ostringstream os;
    os << "information matrix is not positive semi-definite (eigenvalues " << ev.transpose() << ")";
    throw InputError(where, os.str());
  }
  const Vector6d sq = ev.cwiseMax(0.0).cwiseSqrt();
  return sq.asDiagonal() * es.eigenvectors().transpose();
}

using optim_internal::UnionFind;

// Membership of the component containing `anchor` (or, if anchor == npos, the largest one; ties:
// the one holding the smallest frame id) over the edges with use[k] set.
std::vector<bool> MainComponent(size_t num_frames, const std::vector<PoseGraphEdge>& edges,
                                const std::vector<bool>& use, size_t anchor) {
  UnionFind uf(num_frames);
  for (size_t k = 0; k < edges.size(); ++k)
    if (use[k]) uf.Union(edges[k].i, edges[k].j);
  size_t root = 0;
  if (anchor != static_cast<size_t>(-1)) {
    root = uf.Find(anchor);
  } else {
    std::vector<size_t> size(num_frames, 0);
    for (size_t f = 0; f < num_frames; ++f) ++size[uf.Find(f)];
    size_t best = 0;
    for (size_t f = 0; f < num_frames; ++f)
      if (size[f] > best) {  // roots are the smallest member, so the first maximum is the tie rule
        best = size[f];
        root = f;
      }
  }
  std::vector<bool> in(num_frames, false);
  for (size_t f = 0; f < num_frames; ++f) in[f] = uf.Find(f) == root;
  return in;
}

std::unique_ptr<ceres::LossFunction> MakeLoss(RobustLoss loss, double scale) {
  if (loss == RobustLoss::kHuber) return std::make_unique<ceres::HuberLoss>(scale);
  if (loss == RobustLoss::kCauchy) return std::make_unique<ceres::CauchyLoss>(scale);
  return nullptr;
}

}  // namespace

Choices<RobustLoss> RobustLossChoices() {
  return {{"huber", RobustLoss::kHuber}, {"cauchy", RobustLoss::kCauchy}, {"none", RobustLoss::kNone}};
}

Choices<LoopOutlierRejection> LoopOutlierRejectionChoices() {
  return {{"switchable", LoopOutlierRejection::kSwitchable},
          {"prune", LoopOutlierRejection::kPrune},
          {"none", LoopOutlierRejection::kNone}};
}

void PoseGraphOptions::Check() const {
  if (!(loss_scale > 0)) throw ConfigError("must be > 0; got " + std::to_string(loss_scale), "pose_graph.loss_scale");
  if (!(switch_prior_weight > 0))
    throw ConfigError("must be > 0; got " + std::to_string(switch_prior_weight), "pose_graph.switch_prior_weight");
  if (!(switch_inactive_below > 0 && switch_inactive_below < 1))
    throw ConfigError("must be in (0, 1); got " + std::to_string(switch_inactive_below),
                      "pose_graph.switch_inactive_below");
  if (!(prune_chi2_threshold > 0))
    throw ConfigError("must be > 0; got " + std::to_string(prune_chi2_threshold), "pose_graph.prune_chi2_threshold");
  if (max_prune_rounds < 1)
    throw ConfigError("must be >= 1; got " + std::to_string(max_prune_rounds), "pose_graph.max_prune_rounds");
  if (max_iterations < 1)
    throw ConfigError("must be >= 1; got " + std::to_string(max_iterations), "pose_graph.max_iterations");
  if (num_threads < 1) throw ConfigError("must be >= 1; got " + std::to_string(num_threads), "pose_graph.num_threads");
  CheckLinearSolver(linear_solver, PoseGraphLinearSolverChoices(), "pose_graph.linear_solver");
  if (!(function_tolerance > 0))
    throw ConfigError("must be > 0; got " + std::to_string(function_tolerance), "pose_graph.function_tolerance");
  if (!(gradient_tolerance > 0))
    throw ConfigError("must be > 0; got " + std::to_string(gradient_tolerance), "pose_graph.gradient_tolerance");
  if (!(parameter_tolerance > 0))
    throw ConfigError("must be > 0; got " + std::to_string(parameter_tolerance), "pose_graph.parameter_tolerance");
}

double PoseGraphEdgeChi2(const PoseGraphEdge& edge, const Rigid3d& wi, const Rigid3d& wj) {
  Vector6d e;
  EdgeError(edge.j_from_i.rotation, edge.j_from_i.translation, wi.translation.data(), wi.rotation.coeffs().data(),
            wj.translation.data(), wj.rotation.coeffs().data(), e.data());
  return e.dot(edge.information * e);
}

PoseGraphResult OptimizePoseGraph(const std::vector<Rigid3d>& initial, const std::vector<PoseGraphEdge>& edges,
                                  const PoseGraphOptions& options) {
  options.Check();
  const size_t n = initial.size();
  const size_t m = edges.size();
  std::vector<Matrix6d> sqrt_info(m);
  for (size_t k = 0; k < m; ++k) {
    const PoseGraphEdge& e = edges[k];
    const std::string where = "pose_graph.edges[" + std::to_string(k) + "]";
    if (e.i >= n || e.j >= n)
      throw InputError(where, "frame id " + std::to_string(std::max(e.i, e.j)) + " out of range (" +
                                  std::to_string(n) + " poses)");
    if (e.i == e.j) throw InputError(where, "edge connects frame " + std::to_string(e.i) + " to itself");
    if (!e.j_from_i.translation.allFinite() || !e.j_from_i.rotation.coeffs().allFinite() ||
        std::abs(e.j_from_i.rotation.norm() - 1.0) > 1e-6)
      throw InputError(where, "measurement is not finite or its quaternion is not unit");
    sqrt_info[k] = SqrtInformation(e.information, k);
  }
  for (size_t f = 0; f < n; ++f)
    if (!initial[f].translation.allFinite() || !initial[f].rotation.coeffs().allFinite())
      throw InputError("pose_graph.initial[" + std::to_string(f) + "]", "initial pose is not finite");

  PoseGraphResult result;
  result.world_from_cam = initial;
  result.edges.assign(m, PoseGraphEdgeResult{});
  if (n == 0) {
    result.converged = true;
    return result;
  }

  // rejected: loop edges switched off or pruned; use: edges in the current problem.
  std::vector<bool> rejected(m, false), use(m, true);
  std::vector<bool> in_main = MainComponent(n, edges, use, static_cast<size_t>(-1));
  size_t anchor = 0;
  while (!in_main[anchor]) ++anchor;

  // Parameter storage: per frame t (3) and q (4, Eigen order x y z w); per edge one switch.
  // One buffer in a fixed layout, so no heap-layout dependence can creep into Ceres' orderings.
  std::vector<double> params(7 * n + m, 1.0);
  double* t = params.data();  // translation of world_from_cam, 3 per frame
  double* q = t + 3 * n;      // rotation of world_from_cam, x y z w, 4 per frame
  double* s = q + 4 * n;      // switch per edge (used by switchable loop edges), starts at 1
  for (size_t f = 0; f < n; ++f) {
    Eigen::Vector3d::Map(&t[3 * f]) = initial[f].translation;
    Eigen::Vector4d::Map(&q[4 * f]) = initial[f].rotation.normalized().coeffs();
  }
  for (size_t k = 0; k < m; ++k) use[k] = in_main[edges[k].i] && in_main[edges[k].j];

  const bool switchable = options.outlier_rejection == LoopOutlierRejection::kSwitchable;
  std::vector<bool> is_switched(m, false);
  for (size_t k = 0; k < m; ++k) is_switched[k] = switchable && edges[k].kind == PoseGraphEdge::kLoop;

  auto solve_once = [&](bool hold_switches) {
    ceres::Problem problem;
    std::vector<bool> frame_used(n, false);
    for (size_t k = 0; k < m; ++k) {
      if (!use[k]) continue;
      const PoseGraphEdge& e = edges[k];
      double* ti = &t[3 * e.i];
      double* qi = &q[4 * e.i];
      double* tj = &t[3 * e.j];
      double* qj = &q[4 * e.j];
      const bool robust = e.kind == PoseGraphEdge::kLoop || options.robust_loss_on_odometry;
      ceres::LossFunction* loss = robust ? MakeLoss(options.robust_loss, options.loss_scale).release() : nullptr;
      if (is_switched[k]) {
        auto* cost = new ceres::AutoDiffCostFunction<SwitchableEdgeCost, 6, 3, 4, 3, 4, 1>(
            new SwitchableEdgeCost(e.j_from_i, sqrt_info[k]));
        problem.AddResidualBlock(cost, loss, ti, qi, tj, qj, &s[k]);
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SwitchPriorCost, 1, 1>(
                                     new SwitchPriorCost(options.switch_prior_weight)),
                                 nullptr, &s[k]);
        problem.SetParameterLowerBound(&s[k], 0, 0.0);
        problem.SetParameterUpperBound(&s[k], 0, 1.0);
        if (hold_switches) problem.SetParameterBlockConstant(&s[k]);
      } else {
        auto* cost =
            new ceres::AutoDiffCostFunction<EdgeCost, 6, 3, 4, 3, 4>(new EdgeCost(e.j_from_i, sqrt_info[k]));
        problem.AddResidualBlock(cost, loss, ti, qi, tj, qj);
      }
      frame_used[e.i] = frame_used[e.j] = true;
    }
    for (size_t f = 0; f < n; ++f)
      if (frame_used[f]) problem.SetManifold(&q[4 * f], new ceres::EigenQuaternionManifold);
    if (frame_used[anchor]) {
      problem.SetParameterBlockConstant(&t[3 * anchor]);
      problem.SetParameterBlockConstant(&q[4 * anchor]);
    }
    ceres::Solver::Options so;
    so.minimizer_type = ceres::TRUST_REGION;
    so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    so.linear_solver_type = options.linear_solver;
    so.sparse_linear_algebra_library_type =
        static_cast<ceres::SparseLinearAlgebraLibraryType>(optim_internal::SparseLibraryId());
    so.max_num_iterations = options.max_iterations;
    // Ceres sums per-thread partial costs and gradients in scheduling order; with > 1 thread the
    // last bits (and so, at times, a step decision) change between runs: the 1000-frame graph of
    // benchmarks/runtime/optim_pose_graph_bench.cc is not bit-equal 1 vs 2 threads. 1 thread unless allowed.
    so.num_threads = options.allow_thread_nondeterminism ? options.num_threads : 1;
    so.function_tolerance = options.function_tolerance;
    so.gradient_tolerance = options.gradient_tolerance;
    so.parameter_tolerance = options.parameter_tolerance;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary summary;
    if (problem.NumResidualBlocks() > 0) ceres::Solve(so, &problem, &summary);
    ++result.num_solves;
    if (result.num_solves == 1) result.initial_cost = summary.initial_cost;
    result.final_cost = summary.final_cost;
    result.iterations += static_cast<int>(summary.iterations.size());
    result.converged = problem.NumResidualBlocks() == 0 || summary.termination_type == ceres::CONVERGENCE;
    result.brief_report += "solve " + std::to_string(result.num_solves) + ": " + summary.BriefReport() + "\n";
    result.full_report +=
        "=== pose graph solve " + std::to_string(result.num_solves) + " ===\n" + summary.FullReport() + "\n";
  };
  auto pose = [&](size_t f) {
    return Rigid3d(Eigen::Quaterniond(Eigen::Map<const Eigen::Vector4d>(&q[4 * f])).normalized(),
                   Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(&t[3 * f])));
  };
  auto chi2 = [&](size_t k) { return PoseGraphEdgeChi2(edges[k], pose(edges[k].i), pose(edges[k].j)); };
  // After rejections changed: the component holding the anchor over the edges not rejected;
  // frames cut off from it go back to their initial pose.
  auto reconnect = [&]() {
    std::vector<bool> ok(m);
    for (size_t k = 0; k < m; ++k) ok[k] = !rejected[k];
    in_main = MainComponent(n, edges, ok, anchor);
    for (size_t k = 0; k < m; ++k) use[k] = ok[k] && in_main[edges[k].i] && in_main[edges[k].j];
    for (size_t f = 0; f < n; ++f)
      if (!in_main[f]) {
        Eigen::Vector3d::Map(&t[3 * f]) = initial[f].translation;
        Eigen::Vector4d::Map(&q[4 * f]) = initial[f].rotation.normalized().coeffs();
      }
  };

  if (switchable) {
    // Released from the start, a switch sees the loop's full initial drift error (chi2 often
    // 1e3..1e4) and drops to 0 before the poses can move: the correct loops are lost. A first
    // solve with the switches held at 1 (robust loss only) spreads the drift, so that afterwards
    // only loops inconsistent with the rest keep a large error.
    if (options.switch_warm_start) solve_once(true);
    solve_once(false);
    bool removed = false;
    for (size_t k = 0; k < m; ++k)
      if (use[k] && is_switched[k] && s[k] < options.switch_inactive_below) rejected[k] = removed = true;
    if (removed && options.resolve_without_inactive) {
      reconnect();
      solve_once(false);
    }
  } else if (options.outlier_rejection == LoopOutlierRejection::kPrune) {
    solve_once(false);
    // Each round rejects the loop edges above the threshold and restores rejected ones that fit
    // the current solution again (a gross outlier can push correct loops over the threshold in
    // the first solve); stops when nothing changes.
    for (int round = 0; round < options.max_prune_rounds; ++round) {
      bool changed = false;
      for (size_t k = 0; k < m; ++k) {
        if (edges[k].kind != PoseGraphEdge::kLoop || !in_main[edges[k].i] || !in_main[edges[k].j]) continue;
        const bool fits = chi2(k) <= options.prune_chi2_threshold;
        if (rejected[k] == fits) {
          rejected[k] = !fits;
          changed = true;
        }
      }
      if (!changed) break;
      reconnect();
      solve_once(false);
    }
  } else {
    solve_once(false);
  }

  for (size_t f = 0; f < n; ++f) {
    result.world_from_cam[f] = in_main[f] && f != anchor ? pose(f) : initial[f];  // the gauge stays bit-exact
  }
  result.in_main_component = in_main;
  result.num_disconnected_frames = static_cast<int>(std::count(in_main.begin(), in_main.end(), false));
  for (size_t k = 0; k < m; ++k) {
    PoseGraphEdgeResult& er = result.edges[k];
    er.chi2 = PoseGraphEdgeChi2(edges[k], result.world_from_cam[edges[k].i], result.world_from_cam[edges[k].j]);
    er.switch_value = is_switched[k] ? s[k] : 1.0;
    er.active = use[k] && !rejected[k] && (!is_switched[k] || s[k] >= options.switch_inactive_below);
    if (edges[k].kind == PoseGraphEdge::kLoop && !er.active && in_main[edges[k].i] && in_main[edges[k].j])
      ++result.num_inactive_loop_edges;
  }
  return result;
}

}  // namespace recon
