#include "pipeline/retrieval/loop_score.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "pipeline/core/error.h"

namespace recon {

void LoopScoreOptions::Check() const {
  auto num = [](double v) { return std::to_string(v); };
  if (!(cone_angle_deg > 0 && cone_angle_deg < 180))
    throw ConfigError("must be in (0, 180); got " + num(cone_angle_deg), "loop_score.cone_angle_deg");
  if (butterworth_order < 1)
    throw ConfigError("must be >= 1; got " + std::to_string(butterworth_order), "loop_score.butterworth_order");
  if (!(d_max_m >= 0) || !std::isfinite(d_max_m))
    throw ConfigError("must be >= 0 and finite; got " + num(d_max_m), "loop_score.d_max_m");
  if (min_valid_pairs < 0)
    throw ConfigError("must be >= 0; got " + std::to_string(min_valid_pairs), "loop_score.min_valid_pairs");
  if (!(penalty_variance > 0))
    throw ConfigError("must be > 0; got " + num(penalty_variance), "loop_score.penalty_variance");
  if (!(accept_threshold >= 0 && accept_threshold <= 1))
    throw ConfigError("must be in [0, 1]; got " + num(accept_threshold), "loop_score.accept_threshold");
}

LoopScoreResult ScoreCandidateTransform(const std::vector<Eigen::Vector3d>& query_points,
                                        const std::vector<Eigen::Vector3d>& candidate_points,
                                        const Rigid3d& candidate_from_query, const LoopScoreOptions& options) {
  options.Check();
  if (query_points.size() != candidate_points.size())
    throw InputError("loop_score", std::to_string(query_points.size()) + " query points but " +
                                       std::to_string(candidate_points.size()) + " candidate points");
  LoopScoreResult r;
  const size_t n = query_points.size();
  r.num_pairs = static_cast<int>(n);
  r.s.assign(n, 0.0);
  for (size_t i = 0; i < n; ++i)
    if (!query_points[i].allFinite() || !candidate_points[i].allFinite())
      throw InputError("loop_score", "point " + std::to_string(i) + " is not finite");
  double d_max = options.d_max_m;
  if (d_max == 0)
    for (const Eigen::Vector3d& p : candidate_points) d_max = std::max(d_max, p.norm());
  r.d_max_m = d_max;
  const double theta = options.cone_angle_deg * M_PI / 180.0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p2 = candidate_from_query * query_points[i];  // p''
    const Eigen::Vector3d& p1 = candidate_points[i];                    // p'
    const double d2 = p2.norm(), d1 = p1.norm();
    if (!(d1 > 0 && d2 > 0)) continue;
    const double angle = std::atan2(p2.cross(p1).norm(), p2.dot(p1));  // in [0, pi]
    if (angle > theta) continue;
    const double ratio = d_max > 0 ? std::min(d1, d2) / d_max : 0.0;
    const double weight = 1.0 / (1.0 + std::pow(ratio, 2 * options.butterworth_order));
    r.s[i] = (1.0 - angle / theta) * weight;
    r.sum_s += r.s[i];
    ++r.num_valid;
  }
  const int denom = options.normalise_by_all ? r.num_pairs : r.num_valid;
  if (r.num_valid < options.min_valid_pairs) {
    const double dn = r.num_valid - options.min_valid_pairs;
    r.penalty = std::exp(-dn * dn / options.penalty_variance);
  }
  r.score = denom > 0 ? r.sum_s / denom * r.penalty : 0.0;
  r.accepted = r.score >= options.accept_threshold;
  return r;
}

int BestCandidateTransform(const std::vector<Eigen::Vector3d>& query_points,
                           const std::vector<Eigen::Vector3d>& candidate_points, const std::vector<Rigid3d>& candidates,
                           const LoopScoreOptions& options, LoopScoreResult* best) {
  int best_index = -1;
  LoopScoreResult best_result;
  for (size_t c = 0; c < candidates.size(); ++c) {
    LoopScoreResult r = ScoreCandidateTransform(query_points, candidate_points, candidates[c], options);
    if (best_index < 0 || r.score > best_result.score) {
      best_index = static_cast<int>(c);
      best_result = std::move(r);
    }
  }
  if (best && best_index >= 0) *best = std::move(best_result);
  return best_index;
}

}  // namespace recon
