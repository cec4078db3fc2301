#include "pipeline/registration/iterative_fit.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "pipeline/core/error.h"
#include "pipeline/core/rigid_fit.h"

namespace recon {

const char* ToString(IterativeFitStatus s) {
  switch (s) {
    case IterativeFitStatus::kConverged:
      return "converged";
    case IterativeFitStatus::kNotConverged:
      return "not_converged";
    case IterativeFitStatus::kTooFewPoints:
      return "too_few_points";
    case IterativeFitStatus::kDegenerate:
      return "degenerate";
  }
  return "unknown";
}

Choices<OutlierRejection> OutlierRejectionChoices() {
  return {{"sigma", OutlierRejection::kSigma}, {"fraction", OutlierRejection::kFraction}};
}

std::string ToString(OutlierRejection r) { return OutlierRejectionChoices().NameOf(r); }

void IterativeFitOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& rule, double v) {
    throw ConfigError(rule + ", got " + std::to_string(v), "iterative_fit." + field);
  };
  if (!(max_mse_m2 > 0) || !std::isfinite(max_mse_m2)) fail("max_mse_m2", "must be > 0 (m^2)", max_mse_m2);
  if (!(max_mean_residual_m >= 0) || !std::isfinite(max_mean_residual_m))
    fail("max_mean_residual_m", "must be >= 0 (m; 0 = off)", max_mean_residual_m);
  if (max_iterations < 1) fail("max_iterations", "must be >= 1", max_iterations);
  if (!(sigma_factor > 0) || !std::isfinite(sigma_factor)) fail("sigma_factor", "must be > 0", sigma_factor);
  if (!(drop_fraction > 0 && drop_fraction < 1)) fail("drop_fraction", "must be in (0, 1)", drop_fraction);
  if (min_inliers < 3) fail("min_inliers", "must be >= 3", min_inliers);
  if (!(min_inlier_fraction >= 0 && min_inlier_fraction <= 1))
    fail("min_inlier_fraction", "must be in [0, 1]", min_inlier_fraction);
}

namespace {

// *order: positions in res, worst first (ties by position, for determinism); returns how many of
// them the rejection rule drops.
size_t RankForDropping(const std::vector<double>& res, double mse_m2, const IterativeFitOptions& options,
                       std::vector<size_t>* order) {
  order->resize(res.size());
  std::iota(order->begin(), order->end(), size_t{0});
  std::sort(order->begin(), order->end(),
            [&](size_t a, size_t b) { return res[a] > res[b] || (res[a] == res[b] && a < b); });
  size_t drop = 0;
  if (options.rejection == OutlierRejection::kSigma) {
    const double thr = options.sigma_factor * std::sqrt(mse_m2);
    while (drop < order->size() && res[(*order)[drop]] > thr) ++drop;
  } else {
    drop = static_cast<size_t>(std::ceil(options.drop_fraction * res.size()));
  }
  return drop;
}

}  // namespace

IterativeFitResult FitRigidIterative(const std::vector<Eigen::Vector3d>& source,
                                     const std::vector<Eigen::Vector3d>& target, const IterativeFitOptions& options) {
  RECON_CHECK(source.size() == target.size());
  options.Check();
  const size_t n = source.size();
  IterativeFitResult result;
  result.inlier_mask.assign(n, 1);
  result.num_inliers = static_cast<int>(n);
  const size_t min_keep = std::max<size_t>(static_cast<size_t>(options.min_inliers),
                                           static_cast<size_t>(std::ceil(options.min_inlier_fraction * n - 1e-9)));
  if (n < static_cast<size_t>(options.min_inliers)) {
    result.status = IterativeFitStatus::kTooFewPoints;
    return result;
  }

  std::vector<uint8_t> mask(n, 1);
  std::vector<size_t> idx(n);
  std::iota(idx.begin(), idx.end(), size_t{0});  // current inliers, ascending
  std::vector<Eigen::Vector3d> src, tgt;
  std::vector<double> res;
  src.reserve(n);
  tgt.reserve(n);
  res.reserve(n);
  while (true) {
    src.clear();
    tgt.clear();
    for (size_t k : idx) {
      src.push_back(source[k]);
      tgt.push_back(target[k]);
    }
    const RigidFitResult fit = FitRigid(src, tgt);
    ++result.iterations;
    if (!fit.ok()) {
      // Keeps the previous fit (if any) in result; the status tells the caller it is not usable as converged.
      result.status = fit.status == RigidFitStatus::kDegenerate ? IterativeFitStatus::kDegenerate
                                                                : IterativeFitStatus::kTooFewPoints;
      return result;
    }
    res.clear();
    double sum_sq = 0, sum_abs = 0;
    for (size_t m = 0; m < idx.size(); ++m) {
      const double r = (tgt[m] - fit.target_from_source * src[m]).norm();
      res.push_back(r);
      sum_sq += r * r;
      sum_abs += r;
    }
    result.target_from_source = fit.target_from_source;
    result.inlier_mask = mask;
    result.num_inliers = static_cast<int>(idx.size());
    result.mse_m2 = sum_sq / idx.size();
    result.mean_residual_m = sum_abs / idx.size();
    const bool mse_ok = result.mse_m2 <= options.max_mse_m2;
    const bool mean_ok = options.max_mean_residual_m <= 0 || result.mean_residual_m <= options.max_mean_residual_m;
    if (mse_ok && mean_ok) {
      result.status = IterativeFitStatus::kConverged;
      return result;
    }
    if (result.iterations >= options.max_iterations) {
      result.status = IterativeFitStatus::kNotConverged;
      return result;
    }
    std::vector<size_t> order;
    size_t drop = RankForDropping(res, result.mse_m2, options, &order);
    if (drop == 0) {  // every residual is within k * RMS: the data are just noisier than the threshold
      result.status = IterativeFitStatus::kNotConverged;
      return result;
    }
    if (idx.size() - std::min(drop, idx.size()) < min_keep) {
      if (idx.size() <= min_keep) {
        result.status = IterativeFitStatus::kTooFewPoints;
        return result;
      }
      drop = idx.size() - min_keep;
    }
    for (size_t m = 0; m < drop; ++m) mask[idx[order[m]]] = 0;
    idx.clear();
    for (size_t k = 0; k < n; ++k)
      if (mask[k]) idx.push_back(k);
  }
}

}  // namespace recon
