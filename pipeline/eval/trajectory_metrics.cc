#include "pipeline/eval/trajectory_metrics.h"

#include <Eigen/SVD>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <tuple>

#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"

namespace recon {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

double RotationAngleDeg(const Eigen::Quaterniond& q) {
  return Rigid3d(q, Eigen::Vector3d::Zero()).AngleRad() * kRadToDeg;
}

std::string Num(double v) { return std::isfinite(v) ? fmt::format("{:.9g}", v) : "null"; }

// Stamps are UNIX seconds: microseconds need 16 significant digits.
std::string Stamp(double v) { return std::isfinite(v) ? fmt::format("{:.6f}", v) : "null"; }

// With no sample the statistics are null, not 0 (a 0 reads as a perfect result).
std::string StatsJson(const ErrorStats& s) {
  if (s.count == 0)
    return "{\"count\": 0, \"rmse\": null, \"mean\": null, \"median\": null, \"std\": null, \"min\": null, "
           "\"max\": null}";
  return "{\"count\": " + std::to_string(s.count) + ", \"rmse\": " + Num(s.rmse) + ", \"mean\": " + Num(s.mean) +
         ", \"median\": " + Num(s.median) + ", \"std\": " + Num(s.std) + ", \"min\": " + Num(s.min) +
         ", \"max\": " + Num(s.max) + "}";
}

std::string RpeJson(const RpeResult& r) {
  const RpeWorstPair& w = r.worst;
  return "{\"delta\": " + Num(r.delta) + ", \"delta_unit\": \"" + r.delta_unit +
         "\", \"num_pairs\": " + std::to_string(r.num_pairs) + ", \"trans_m\": " + StatsJson(r.trans_m) +
         ", \"rot_deg\": " + StatsJson(r.rot_deg) +
         ", \"worst\": {\"estimate_index_0\": " + std::to_string(w.estimate_index_0) +
         ", \"estimate_index_1\": " + std::to_string(w.estimate_index_1) +
         ", \"stamp_est_0_s\": " + Stamp(w.stamp_est_0_s) + ", \"stamp_est_1_s\": " + Stamp(w.stamp_est_1_s) +
         ", \"stamp_gt_0_s\": " + Stamp(w.stamp_gt_0_s) + ", \"stamp_gt_1_s\": " + Stamp(w.stamp_gt_1_s) +
         ", \"trans_error_m\": " + Num(w.trans_error_m) + ", \"rot_error_deg\": " + Num(w.rot_error_deg) + "}}";
}

}  // namespace

void TrajectoryMetricsOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& rule, double v) {
    throw ConfigError(rule + ", got " + std::to_string(v), "eval." + field);
  };
  if (!(max_dt_s > 0) || !std::isfinite(max_dt_s)) fail("max_dt_s", "must be > 0 (s)", max_dt_s);
  if (!std::isfinite(offset_s)) fail("offset_s", "must be finite (s)", offset_s);
  if (rpe_delta_frames < 1) fail("rpe_delta_frames", "must be >= 1", rpe_delta_frames);
  if (!(rpe_delta_s > 0) || !std::isfinite(rpe_delta_s)) fail("rpe_delta_s", "must be > 0 (s)", rpe_delta_s);
  if (!(rpe_time_tolerance_s > 0)) fail("rpe_time_tolerance_s", "must be > 0 (s)", rpe_time_tolerance_s);
}

ErrorStats ComputeErrorStats(const std::vector<double>& values) {
  ErrorStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  std::vector<double> v = values;
  std::sort(v.begin(), v.end());
  const double n = double(v.size());
  double sum = 0, sum_sq = 0;
  for (double x : v) {
    sum += x;
    sum_sq += x * x;
  }
  s.mean = sum / n;
  s.rmse = std::sqrt(sum_sq / n);
  double var = 0;
  for (double x : v) var += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(var / n);
  s.min = v.front();
  s.max = v.back();
  const size_t h = v.size() / 2;
  s.median = v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
  return s;
}

std::optional<size_t> NearestStamp(const std::vector<double>& stamps_s, double t_s, double tolerance_s) {
  if (stamps_s.empty()) return std::nullopt;
  size_t m = size_t(std::lower_bound(stamps_s.begin(), stamps_s.end(), t_s) - stamps_s.begin());
  if (m == stamps_s.size() || (m > 0 && std::abs(stamps_s[m - 1] - t_s) <= std::abs(stamps_s[m] - t_s)))
    m = m - (m > 0);
  if (!(std::abs(stamps_s[m] - t_s) <= tolerance_s)) return std::nullopt;
  return m;
}

std::vector<std::pair<size_t, size_t>> AssociatePoses(const std::vector<StampedPose>& estimate,
                                                      const std::vector<StampedPose>& ground_truth, double max_dt_s,
                                                      double offset_s) {
  std::vector<size_t> gt_order(ground_truth.size());
  std::iota(gt_order.begin(), gt_order.end(), size_t{0});
  std::stable_sort(gt_order.begin(), gt_order.end(),
                   [&](size_t a, size_t b) { return ground_truth[a].timestamp_s < ground_truth[b].timestamp_s; });
  std::vector<double> gt_t(gt_order.size());
  for (size_t k = 0; k < gt_order.size(); ++k) gt_t[k] = ground_truth[gt_order[k]].timestamp_s + offset_s;
  struct Cand {
    double dt;
    size_t e, g;
  };
  std::vector<Cand> cands;
  for (size_t e = 0; e < estimate.size(); ++e) {
    const double t = estimate[e].timestamp_s;
    auto it = std::lower_bound(gt_t.begin(), gt_t.end(), t - max_dt_s);
    for (; it != gt_t.end() && *it <= t + max_dt_s; ++it) {
      const double dt = std::abs(t - *it);
      if (dt < max_dt_s) cands.push_back({dt, e, gt_order[size_t(it - gt_t.begin())]});
    }
  }
  std::sort(cands.begin(), cands.end(),
            [](const Cand& a, const Cand& b) { return std::tie(a.dt, a.e, a.g) < std::tie(b.dt, b.e, b.g); });
  std::vector<uint8_t> used_e(estimate.size(), 0), used_g(ground_truth.size(), 0);
  std::vector<std::pair<size_t, size_t>> out;
  for (const Cand& c : cands) {
    if (used_e[c.e] || used_g[c.g]) continue;
    used_e[c.e] = used_g[c.g] = 1;
    out.emplace_back(c.e, c.g);
  }
  std::sort(out.begin(), out.end(), [&](const auto& a, const auto& b) {
    const double ta = estimate[a.first].timestamp_s, tb = estimate[b.first].timestamp_s;
    return ta < tb || (ta == tb && a.first < b.first);
  });
  return out;
}

AteResult ComputeAte(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                     const std::vector<std::pair<size_t, size_t>>& associations, bool with_scale) {
  if (associations.size() < 3)
    throw InputError("trajectory evaluation",
                     "only " + std::to_string(associations.size()) +
                         " estimated poses have a ground-truth pose close in time (need >= 3)");
  AteResult r;
  r.alignment = with_scale ? "sim3" : "se3";
  std::vector<Eigen::Vector3d> pe, pg;
  pe.reserve(associations.size());
  pg.reserve(associations.size());
  for (const auto& [e, g] : associations) {
    RECON_CHECK(e < estimate.size() && g < ground_truth.size());
    pe.push_back(estimate[e].world_from_cam.translation);
    pg.push_back(ground_truth[g].world_from_cam.translation);
  }
  const RigidFitResult fit = FitRigid(pe, pg, {}, with_scale);
  if (fit.ok()) {
    r.gt_from_estimate = fit.target_from_source;
    r.scale = fit.scale;
  } else {
    Eigen::Vector3d me = Eigen::Vector3d::Zero(), mg = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < pe.size(); ++k) {
      me += pe[k];
      mg += pg[k];
    }
    // Positions on a line (or one point) leave the rotation about the line free. Take the rotation
    // from the orientations instead: the chordal mean of R_gt R_est^T (projected onto SO(3)), then
    // the least-squares translation for that rotation.
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (const auto& [e, g] : associations)
      sum += ground_truth[g].world_from_cam.R() * estimate[e].world_from_cam.R().transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
    const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();
    const double n = double(pe.size());
    r.gt_from_estimate = Rigid3d(R, Eigen::Vector3d(mg / n - R * (me / n)));
    r.scale = 1.0;
    r.alignment_status = "degenerate_rotation_from_orientations";
  }
  const Eigen::Quaterniond& qa = r.gt_from_estimate.rotation;
  for (size_t k = 0; k < associations.size(); ++k) {
    const auto [e, g] = associations[k];
    const Eigen::Vector3d aligned = r.scale * (qa * pe[k]) + r.gt_from_estimate.translation;
    r.estimate_index.push_back(e);
    r.ground_truth_index.push_back(g);
    r.stamp_s.push_back(estimate[e].timestamp_s);
    r.estimate_aligned_m.push_back(aligned);
    r.ground_truth_m.push_back(pg[k]);
    r.trans_error_m.push_back((pg[k] - aligned).norm());
    const Eigen::Quaterniond dq =
        ground_truth[g].world_from_cam.rotation.conjugate() * qa * estimate[e].world_from_cam.rotation;
    r.rot_error_deg.push_back(RotationAngleDeg(dq));
  }
  r.trans_m = ComputeErrorStats(r.trans_error_m);
  r.rot_deg = ComputeErrorStats(r.rot_error_deg);
  r.worst = size_t(std::max_element(r.trans_error_m.begin(), r.trans_error_m.end()) - r.trans_error_m.begin());
  return r;
}

RpeResult ComputeRpe(const std::vector<StampedPose>& estimate, const std::vector<StampedPose>& ground_truth,
                     const std::vector<std::pair<size_t, size_t>>& associations, const std::string& delta_unit,
                     double delta, double time_tolerance_s) {
  RpeResult r;
  r.delta_unit = delta_unit;
  r.delta = delta;
  const size_t n = associations.size();
  std::vector<std::pair<size_t, size_t>> pairs;  // positions in associations
  if (delta_unit == "frames") {
    RECON_CHECK(delta >= 1 && delta == std::floor(delta));
    const size_t d = size_t(delta);
    for (size_t k = 0; k + d < n; ++k) pairs.emplace_back(k, k + d);
  } else {
    RECON_CHECK(delta_unit == "s" && delta > 0);
    std::vector<double> t(n);
    for (size_t k = 0; k < n; ++k) t[k] = estimate[associations[k].first].timestamp_s;
    for (size_t k = 0; k < n; ++k) {
      const std::optional<size_t> m = NearestStamp(t, t[k] + delta, time_tolerance_s);
      if (m && *m > k) pairs.emplace_back(k, *m);
    }
  }
  std::vector<double> te, re;
  te.reserve(pairs.size());
  re.reserve(pairs.size());
  for (const auto& [k, m] : pairs) {
    const auto [e0, g0] = associations[k];
    const auto [e1, g1] = associations[m];
    const Rigid3d a = estimate[e0].world_from_cam.Inverse() * estimate[e1].world_from_cam;
    const Rigid3d b = ground_truth[g0].world_from_cam.Inverse() * ground_truth[g1].world_from_cam;
    const Rigid3d err = a * b.Inverse();  // evaluate_rpe.py: ominus(ominus(est1, est0), ominus(gt1, gt0))
    const double tr = err.translation.norm(), rot = err.AngleRad() * kRadToDeg;
    if (te.empty() || tr > r.worst.trans_error_m) {
      r.worst = {e0,
                 e1,
                 estimate[e0].timestamp_s,
                 estimate[e1].timestamp_s,
                 ground_truth[g0].timestamp_s,
                 ground_truth[g1].timestamp_s,
                 tr,
                 rot};
    }
    te.push_back(tr);
    re.push_back(rot);
  }
  r.num_pairs = static_cast<int>(te.size());
  r.trans_m = ComputeErrorStats(te);
  r.rot_deg = ComputeErrorStats(re);
  return r;
}

TrajectoryEvaluation EvaluateTrajectory(const std::vector<StampedPose>& estimate,
                                        const std::vector<StampedPose>& ground_truth,
                                        const TrajectoryMetricsOptions& o) {
  o.Check();
  TrajectoryEvaluation ev;
  ev.num_estimate = static_cast<int>(estimate.size());
  ev.num_ground_truth = static_cast<int>(ground_truth.size());
  ev.max_dt_s = o.max_dt_s;
  const auto assoc = AssociatePoses(estimate, ground_truth, o.max_dt_s, o.offset_s);
  ev.num_associated = static_cast<int>(assoc.size());
  ev.ate = ComputeAte(estimate, ground_truth, assoc, o.with_scale);
  ev.rpe_frames = ComputeRpe(estimate, ground_truth, assoc, "frames", o.rpe_delta_frames);
  ev.rpe_seconds = ComputeRpe(estimate, ground_truth, assoc, "s", o.rpe_delta_s, o.rpe_time_tolerance_s);
  return ev;
}

std::string TrajectoryEvaluationToJson(const TrajectoryEvaluation& e) {
  const AteResult& a = e.ate;
  std::string worst = "{}";
  if (!a.trans_error_m.empty()) {
    const size_t w = a.worst;
    worst = "{\"estimate_index\": " + std::to_string(a.estimate_index[w]) +
            ", \"ground_truth_index\": " + std::to_string(a.ground_truth_index[w]) +
            ", \"stamp_s\": " + Stamp(a.stamp_s[w]) + ", \"trans_error_m\": " + Num(a.trans_error_m[w]) + "}";
  }
  return "{\"num_estimate\": " + std::to_string(e.num_estimate) +
         ", \"num_ground_truth\": " + std::to_string(e.num_ground_truth) +
         ", \"num_associated\": " + std::to_string(e.num_associated) + ", \"max_dt_s\": " + Num(e.max_dt_s) +
         ",\n \"ate\": {\"alignment\": \"" + a.alignment + "\", \"alignment_status\": \"" + a.alignment_status +
         "\", \"scale\": " + Num(a.scale) + ", \"trans_m\": " + StatsJson(a.trans_m) +
         ", \"rot_deg\": " + StatsJson(a.rot_deg) + ", \"worst\": " + worst +
         "},\n \"rpe_frames\": " + RpeJson(e.rpe_frames) + ",\n \"rpe_seconds\": " + RpeJson(e.rpe_seconds) + "}";
}

std::string TrajectoryEvaluationToText(const TrajectoryEvaluation& e) {
  const std::string note = e.ate.alignment_status == "ok" ? "" : " (" + e.ate.alignment_status + ")";
  std::string out =
      fmt::format("{} estimated, {} ground-truth, {} associated poses (max dt {:.3f} s), ATE alignment {}{}\n",
                  e.num_estimate, e.num_ground_truth, e.num_associated, e.max_dt_s, e.ate.alignment, note);
  out += fmt::format("{:<22} {:>6} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}\n", "metric", "n", "rmse", "mean",
                     "median", "std", "min", "max");
  auto row = [&](const std::string& name, const ErrorStats& s) {
    if (s.count == 0) {
      out += fmt::format("{:<22} {:6d} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}\n", name, 0, "-", "-", "-", "-", "-",
                         "-");
      return;
    }
    out += fmt::format("{:<22} {:6d} {:10.5f} {:10.5f} {:10.5f} {:10.5f} {:10.5f} {:10.5f}\n", name, s.count, s.rmse,
                       s.mean, s.median, s.std, s.min, s.max);
  };
  const std::string d1 = fmt::format("{:g} f", e.rpe_frames.delta), d2 = fmt::format("{:g} s", e.rpe_seconds.delta);
  row("ATE trans [m]", e.ate.trans_m);
  row("ATE rot [deg]", e.ate.rot_deg);
  row("RPE " + d1 + " trans [m]", e.rpe_frames.trans_m);
  row("RPE " + d1 + " rot [deg]", e.rpe_frames.rot_deg);
  row("RPE " + d2 + " trans [m]", e.rpe_seconds.trans_m);
  row("RPE " + d2 + " rot [deg]", e.rpe_seconds.rot_deg);
  return out;
}

}  // namespace recon
