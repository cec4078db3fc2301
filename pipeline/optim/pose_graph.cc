#include "pipeline/optim/pose_graph.h"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>

#include "pipeline/core/error.h"
#include "pipeline/optim/ceres_solve.h"
#include "pipeline/optim/pose_edge_residual.h"
#include "pipeline/optim/solver_util.h"

namespace recon {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

using optim_internal::EdgeError;

struct EdgeCost {
  EdgeCost(const Rigid3d& j_from_i, const Matrix6d& sqrt_info)
      : z_q(j_from_i.rotation), z_t(j_from_i.translation), sqrt_info(sqrt_info) {}
  template <typename T> bool operator()(const T* ti, const T* qi, const T* tj, const T* qj, T* residual) const {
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
  template <typename T> bool operator()(const T* s, T* residual) const {
    residual[0] = T(sqrt_weight) * (T(1) - s[0]);
    return true;
  }
  double sqrt_weight;
};

Matrix6d SqrtInformation(const Matrix6d& info, size_t edge_index) {
  return optim_internal::SqrtInformation(info, "pose_graph.edges[" + std::to_string(edge_index) + "]");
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

namespace {

// Throws InputError for a malformed edge or initial pose; returns the edges' square-root information.
std::vector<Matrix6d> CheckInputs(const std::vector<Rigid3d>& initial, const std::vector<PoseGraphEdge>& edges) {
  const size_t n = initial.size();
  std::vector<Matrix6d> sqrt_info(edges.size());
  for (size_t k = 0; k < edges.size(); ++k) {
    const PoseGraphEdge& e = edges[k];
    const std::string where = "pose_graph.edges[" + std::to_string(k) + "]";
    if (e.i >= n || e.j >= n)
      throw InputError(
          where, "frame id " + std::to_string(std::max(e.i, e.j)) + " out of range (" + std::to_string(n) + " poses)");
    if (e.i == e.j) throw InputError(where, "edge connects frame " + std::to_string(e.i) + " to itself");
    if (!e.j_from_i.translation.allFinite() || !e.j_from_i.rotation.coeffs().allFinite() ||
        std::abs(e.j_from_i.rotation.norm() - 1.0) > 1e-6)
      throw InputError(where, "measurement is not finite or its quaternion is not unit");
    sqrt_info[k] = SqrtInformation(e.information, k);
  }
  for (size_t f = 0; f < n; ++f)
    if (!initial[f].translation.allFinite() || !initial[f].rotation.coeffs().allFinite())
      throw InputError("pose_graph.initial[" + std::to_string(f) + "]", "initial pose is not finite");
  return sqrt_info;
}

// The state of one optimisation: poses, switches, which edges are in the problem, the result so far.
class PoseGraphSolver {
 public:
  PoseGraphSolver(const std::vector<Rigid3d>& initial, const std::vector<PoseGraphEdge>& edges,
                  const PoseGraphOptions& options, std::vector<Matrix6d> sqrt_info)
      : initial_(initial),
        edges_(edges),
        o_(options),
        n_(initial.size()),
        m_(edges.size()),
        sqrt_info_(std::move(sqrt_info)),
        rejected_(m_, false),
        use_(m_, true),
        is_switched_(m_, false),
        params_(7 * n_ + m_, 1.0) {
    in_main_ = MainComponent(n_, edges_, use_, static_cast<size_t>(-1));
    while (!in_main_[anchor_]) ++anchor_;
    // Parameter storage: per frame t (3) and q (4, Eigen order x y z w); per edge one switch.
    // One buffer in a fixed layout, so no heap-layout dependence can creep into Ceres' orderings.
    t_ = params_.data();  // translation of world_from_cam, 3 per frame
    q_ = t_ + 3 * n_;     // rotation of world_from_cam, x y z w, 4 per frame
    s_ = q_ + 4 * n_;     // switch per edge (used by switchable loop edges), starts at 1
    for (size_t f = 0; f < n_; ++f) {
      Eigen::Vector3d::Map(&t_[3 * f]) = initial_[f].translation;
      Eigen::Vector4d::Map(&q_[4 * f]) = initial_[f].rotation.normalized().coeffs();
    }
    for (size_t k = 0; k < m_; ++k) use_[k] = in_main_[edges_[k].i] && in_main_[edges_[k].j];
    const bool switchable = o_.outlier_rejection == LoopOutlierRejection::kSwitchable;
    for (size_t k = 0; k < m_; ++k) is_switched_[k] = switchable && edges_[k].kind == PoseGraphEdge::kLoop;
    result_.world_from_cam = initial_;
    result_.edges.assign(m_, PoseGraphEdgeResult{});
  }

  void RunSwitchable() {
    // Released from the start, a switch sees the loop's full initial drift error (chi2 often
    // 1e3..1e4) and drops to 0 before the poses can move: the correct loops are lost. A first
    // solve with the switches held at 1 (robust loss only) spreads the drift, so that afterwards
    // only loops inconsistent with the rest keep a large error.
    if (o_.switch_warm_start) SolveOnce(true);
    SolveOnce(false);
    bool removed = false;
    for (size_t k = 0; k < m_; ++k)
      if (use_[k] && is_switched_[k] && s_[k] < o_.switch_inactive_below) rejected_[k] = removed = true;
    if (removed && o_.resolve_without_inactive) {
      Reconnect();
      SolveOnce(false);
    }
  }

  void RunPrune() {
    SolveOnce(false);
    // Each round rejects the loop edges above the threshold and restores rejected ones that fit
    // the current solution again (a gross outlier can push correct loops over the threshold in
    // the first solve); stops when nothing changes.
    for (int round = 0; round < o_.max_prune_rounds; ++round) {
      bool changed = false;
      for (size_t k = 0; k < m_; ++k) {
        if (edges_[k].kind != PoseGraphEdge::kLoop || !in_main_[edges_[k].i] || !in_main_[edges_[k].j]) continue;
        const bool fits = Chi2(k) <= o_.prune_chi2_threshold;
        if (rejected_[k] == fits) {
          rejected_[k] = !fits;
          changed = true;
        }
      }
      if (!changed) break;
      Reconnect();
      SolveOnce(false);
    }
  }

  void SolveOnce(bool hold_switches) {
    ceres::Problem problem;
    AddEdges(hold_switches, &problem);
    // With > 1 thread even a step decision can change between runs (the 1000-frame graph of
    // benchmarks/runtime/optim_pose_graph_bench.cc): ceres_solve.h, one thread unless allowed.
    const ceres::Solver::Options so = optim_internal::LevenbergMarquardtOptions(o_);
    ceres::Solver::Summary summary;
    if (problem.NumResidualBlocks() > 0) ceres::Solve(so, &problem, &summary);
    PoseGraphResult& r = result_;
    ++r.num_solves;
    if (r.num_solves == 1) r.initial_cost = summary.initial_cost;
    r.final_cost = summary.final_cost;
    r.iterations += static_cast<int>(summary.iterations.size());
    r.converged = problem.NumResidualBlocks() == 0 || summary.termination_type == ceres::CONVERGENCE;
    r.brief_report += "solve " + std::to_string(r.num_solves) + ": " + summary.BriefReport() + "\n";
    r.full_report += "=== pose graph solve " + std::to_string(r.num_solves) + " ===\n" + summary.FullReport() + "\n";
  }

  PoseGraphResult Finish() {
    PoseGraphResult& r = result_;
    for (size_t f = 0; f < n_; ++f) {
      r.world_from_cam[f] = in_main_[f] && f != anchor_ ? Pose(f) : initial_[f];  // the gauge stays bit-exact
    }
    r.in_main_component = in_main_;
    r.num_disconnected_frames = static_cast<int>(std::count(in_main_.begin(), in_main_.end(), false));
    for (size_t k = 0; k < m_; ++k) {
      PoseGraphEdgeResult& er = r.edges[k];
      er.chi2 = PoseGraphEdgeChi2(edges_[k], r.world_from_cam[edges_[k].i], r.world_from_cam[edges_[k].j]);
      er.switch_value = is_switched_[k] ? s_[k] : 1.0;
      er.active = use_[k] && !rejected_[k] && (!is_switched_[k] || s_[k] >= o_.switch_inactive_below);
      if (edges_[k].kind == PoseGraphEdge::kLoop && !er.active && in_main_[edges_[k].i] && in_main_[edges_[k].j])
        ++r.num_inactive_loop_edges;
    }
    return r;
  }

 private:
  // The edges in use (switchable loop edges with their switch and its prior), the anchor fixed.
  void AddEdges(bool hold_switches, ceres::Problem* problem) {
    std::vector<bool> frame_used(n_, false);
    for (size_t k = 0; k < m_; ++k) {
      if (!use_[k]) continue;
      const PoseGraphEdge& e = edges_[k];
      double* ti = &t_[3 * e.i];
      double* qi = &q_[4 * e.i];
      double* tj = &t_[3 * e.j];
      double* qj = &q_[4 * e.j];
      const bool robust = e.kind == PoseGraphEdge::kLoop || o_.robust_loss_on_odometry;
      ceres::LossFunction* loss = robust ? MakeLoss(o_.robust_loss, o_.loss_scale).release() : nullptr;
      if (is_switched_[k]) {
        auto* cost = new ceres::AutoDiffCostFunction<SwitchableEdgeCost, 6, 3, 4, 3, 4, 1>(
            new SwitchableEdgeCost(e.j_from_i, sqrt_info_[k]));
        problem->AddResidualBlock(cost, loss, ti, qi, tj, qj, &s_[k]);
        problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<SwitchPriorCost, 1, 1>(new SwitchPriorCost(o_.switch_prior_weight)),
            nullptr, &s_[k]);
        problem->SetParameterLowerBound(&s_[k], 0, 0.0);
        problem->SetParameterUpperBound(&s_[k], 0, 1.0);
        if (hold_switches) problem->SetParameterBlockConstant(&s_[k]);
      } else {
        auto* cost = new ceres::AutoDiffCostFunction<EdgeCost, 6, 3, 4, 3, 4>(new EdgeCost(e.j_from_i, sqrt_info_[k]));
        problem->AddResidualBlock(cost, loss, ti, qi, tj, qj);
      }
      frame_used[e.i] = frame_used[e.j] = true;
    }
    for (size_t f = 0; f < n_; ++f)
      if (frame_used[f]) problem->SetManifold(&q_[4 * f], new ceres::EigenQuaternionManifold);
    if (frame_used[anchor_]) {
      problem->SetParameterBlockConstant(&t_[3 * anchor_]);
      problem->SetParameterBlockConstant(&q_[4 * anchor_]);
    }
  }

  Rigid3d Pose(size_t f) const {
    return Rigid3d(Eigen::Quaterniond(Eigen::Map<const Eigen::Vector4d>(&q_[4 * f])).normalized(),
                   Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(&t_[3 * f])));
  }
  double Chi2(size_t k) const { return PoseGraphEdgeChi2(edges_[k], Pose(edges_[k].i), Pose(edges_[k].j)); }

  // After rejections changed: the component holding the anchor over the edges not rejected;
  // frames cut off from it go back to their initial pose.
  void Reconnect() {
    std::vector<bool> ok(m_);
    for (size_t k = 0; k < m_; ++k) ok[k] = !rejected_[k];
    in_main_ = MainComponent(n_, edges_, ok, anchor_);
    for (size_t k = 0; k < m_; ++k) use_[k] = ok[k] && in_main_[edges_[k].i] && in_main_[edges_[k].j];
    for (size_t f = 0; f < n_; ++f)
      if (!in_main_[f]) {
        Eigen::Vector3d::Map(&t_[3 * f]) = initial_[f].translation;
        Eigen::Vector4d::Map(&q_[4 * f]) = initial_[f].rotation.normalized().coeffs();
      }
  }

  const std::vector<Rigid3d>& initial_;
  const std::vector<PoseGraphEdge>& edges_;
  const PoseGraphOptions& o_;
  const size_t n_, m_;
  const std::vector<Matrix6d> sqrt_info_;
  // rejected: loop edges switched off or pruned; use: edges in the current problem.
  std::vector<bool> rejected_, use_, is_switched_, in_main_;
  size_t anchor_ = 0;
  std::vector<double> params_;
  double *t_ = nullptr, *q_ = nullptr, *s_ = nullptr;
  PoseGraphResult result_;
};

}  // namespace

PoseGraphResult OptimizePoseGraph(const std::vector<Rigid3d>& initial, const std::vector<PoseGraphEdge>& edges,
                                  const PoseGraphOptions& options) {
  options.Check();
  std::vector<Matrix6d> sqrt_info = CheckInputs(initial, edges);
  if (initial.empty()) {
    PoseGraphResult result;
    result.edges.assign(edges.size(), PoseGraphEdgeResult{});
    result.converged = true;
    return result;
  }
  PoseGraphSolver solver(initial, edges, options, std::move(sqrt_info));
  if (options.outlier_rejection == LoopOutlierRejection::kSwitchable)
    solver.RunSwitchable();
  else if (options.outlier_rejection == LoopOutlierRejection::kPrune)
    solver.RunPrune();
  else
    solver.SolveOnce(false);
  return solver.Finish();
}

}  // namespace recon
