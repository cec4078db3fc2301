#include "pipeline/registration/sensor_estimate.h"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"

namespace recon {

Choices<SensorParameterMode> SensorParameterModeChoices() {
  return {{"estimate", SensorParameterMode::kEstimate}, {"fixed", SensorParameterMode::kFixed}};
}

Choices<DepthReadoutMode> DepthReadoutModeChoices() {
  return {{"tied", DepthReadoutMode::kTied}, {"fixed", DepthReadoutMode::kFixed}};
}

void SensorEstimateOptions::Check() const { CheckLimits(*this); }

namespace {

// r^T C^-1 r and log det C of one correspondence; false when C is not positive definite.
bool Normalised(const FittedCorrespondence& c, const Intrinsics& k, const PointNoiseModel& noise, double* chi2,
                double* log_det) {
  const Eigen::Matrix3d C = noise.ResidualCovariance(c.src, c.dst, c.R, k);
  const Eigen::LLT<Eigen::Matrix3d> llt(C);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Vector3d r = c.R * c.src + c.t - c.dst;
  const Eigen::Vector3d w = llt.matrixL().solve(r);
  *chi2 = w.squaredNorm();
  const Eigen::Vector3d d = llt.matrixL().toDenseMatrix().diagonal();
  *log_det = 2.0 * (std::log(d(0)) + std::log(d(1)) + std::log(d(2)));
  return true;
}

PointNoiseModel WithCoeff(PointNoiseModel noise, double c) {
  noise.depth_sigma_coeff_per_m = c;
  return noise;
}

}  // namespace

double DepthNoiseNll(const std::vector<FittedCorrespondence>& corr, const Intrinsics& k, PointNoiseModel noise,
                     double coeff_per_m) {
  noise = WithCoeff(noise, coeff_per_m);
  double nll = 0.0;
  for (const FittedCorrespondence& c : corr) {
    double chi2 = 0, log_det = 0;
    if (Normalised(c, k, noise, &chi2, &log_det)) nll += 0.5 * (chi2 + log_det);
  }
  return nll;
}

double RobustFitCost(const std::vector<FittedCorrespondence>& corr, const Intrinsics& k, const PointNoiseModel& noise,
                     double huber_scale) {
  double cost = 0.0;
  for (const FittedCorrespondence& c : corr) {
    double chi2 = 0, log_det = 0;
    if (!Normalised(c, k, noise, &chi2, &log_det)) continue;
    const double x = std::sqrt(chi2);
    cost += x <= huber_scale ? 0.5 * chi2 : huber_scale * (x - 0.5 * huber_scale);
  }
  return cost;
}

EstimatedParameter MinimumOfProfile(const std::vector<std::pair<double, double>>& profile, double fallback,
                                    double min_range, double max_sigma) {
  EstimatedParameter p;
  p.profile = profile;
  p.value = fallback;
  if (profile.size() < 3) {
    p.note = "too few candidates";
    return p;
  }
  size_t best = 0;
  double lo = profile[0].second, hi = profile[0].second;
  for (size_t i = 1; i < profile.size(); ++i) {
    if (profile[i].second < profile[best].second) best = i;
    lo = std::min(lo, profile[i].second);
    hi = std::max(hi, profile[i].second);
  }
  if (!(hi - lo >= min_range)) {
    p.note = fmt::format("not constrained by the session (profile range {:.3g} < {:.3g})", hi - lo, min_range);
    return p;
  }
  // Parabola through the best point and its neighbours (an end point: its two inner neighbours,
  // for the curvature only).
  const size_t m = std::clamp<size_t>(best, 1, profile.size() - 2);
  const double x0 = profile[m - 1].first, x1 = profile[m].first, x2 = profile[m + 1].first;
  const double y0 = profile[m - 1].second, y1 = profile[m].second, y2 = profile[m + 1].second;
  const double d01 = (y1 - y0) / (x1 - x0), d12 = (y2 - y1) / (x2 - x1);
  const double a = (d12 - d01) / (x2 - x0);  // cost ~ a x^2 + ...
  double x = profile[best].first;
  if (best == m && a > 0) {
    const double den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0);
    if (den != 0)
      x = std::clamp(x1 - 0.5 * ((x1 - x0) * (x1 - x0) * (y1 - y2) - (x1 - x2) * (x1 - x2) * (y1 - y0)) / den, x0, x2);
  }
  const double sigma = a > 0 ? 1.0 / std::sqrt(2.0 * a) : std::numeric_limits<double>::infinity();
  if (!(sigma <= max_sigma)) {
    p.note = fmt::format("not constrained by the session (sigma {:.3g} > {:.3g})", sigma, max_sigma);
    return p;
  }
  p.value = x;
  p.sigma = sigma;
  p.estimated = true;
  p.note = best == m ? "estimated" : "estimated (at the end of the candidate range)";
  return p;
}

EstimatedParameter EstimateDepthNoise(const std::vector<FittedCorrespondence>& corr, const Intrinsics& k,
                                      const PointNoiseModel& noise, double lo, double hi,
                                      const SensorEstimateOptions& o) {
  EstimatedParameter p;
  p.value = noise.depth_sigma_coeff_per_m;
  if (static_cast<int>(corr.size()) < o.min_correspondences) {
    p.note = fmt::format("too few kept correspondences ({} < {})", corr.size(), o.min_correspondences);
    return p;
  }
  auto nll = [&](double log_c) {
    const double c = std::exp(log_c);
    const double v = DepthNoiseNll(corr, k, noise, c);
    p.profile.push_back({c, v});
    return v;
  };
  // Golden section on log c: the NLL is unimodal in the noise scale.
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = std::log(lo), b = std::log(hi);
  double x1 = b - g * (b - a), x2 = a + g * (b - a);
  double f1 = nll(x1), f2 = nll(x2);
  while (b - a > 1e-3) {
    if (f1 < f2) {
      b = x2, x2 = x1, f2 = f1;
      x1 = b - g * (b - a), f1 = nll(x1);
    } else {
      a = x1, x1 = x2, f1 = f2;
      x2 = a + g * (b - a), f2 = nll(x2);
    }
  }
  const double c = std::exp(0.5 * (a + b));
  const double at_lo = DepthNoiseNll(corr, k, noise, lo), at_hi = DepthNoiseNll(corr, k, noise, hi);
  const double at_c = DepthNoiseNll(corr, k, noise, c);
  if (std::min(at_lo, at_hi) - at_c < o.min_profile_range) {
    p.note = fmt::format("not constrained: the likelihood is flat or peaks at a bound of [{:.3g}, {:.3g}] 1/m", lo, hi);
    return p;
  }
  const double h = 0.05 * c;
  const double d2 = (DepthNoiseNll(corr, k, noise, c + h) - 2 * at_c + DepthNoiseNll(corr, k, noise, c - h)) / (h * h);
  p.value = c;
  p.sigma = d2 > 0 ? 1.0 / std::sqrt(d2) : std::numeric_limits<double>::infinity();
  p.estimated = true;
  p.note = "estimated";
  std::sort(p.profile.begin(), p.profile.end());
  return p;
}

std::string SensorEstimate::Summary() const {
  auto one = [](const char* name, const EstimatedParameter& p, double scale, const char* unit) {
    if (!p.estimated) return fmt::format("{} {:.3g} {} ({})", name, p.value * scale, unit, p.note);
    return fmt::format("{} {:.3g} +- {:.2g} {}", name, p.value * scale, p.sigma * scale, unit);
  };
  const bool tied = depth_readout_s.note.rfind("tied", 0) == 0;
  return "sensor estimate: " + one("colour readout", colour_readout_s, 1e3, "ms") +
         (tied ? " (depth tied)" : fmt::format(", depth readout {:.3g} ms", depth_readout_s.value * 1e3)) + ", " +
         one("depth noise", depth_sigma_coeff_per_m, 1.0, "z^2 1/m");
}

namespace {

void EmitParameter(YAML::Emitter* e, const char* key, const EstimatedParameter& p, const char* unit) {
  *e << YAML::Key << key << YAML::Value << YAML::BeginMap;
  *e << YAML::Key << "value" << YAML::Value << p.value;
  *e << YAML::Key << "sigma" << YAML::Value << p.sigma;
  *e << YAML::Key << "unit" << YAML::Value << unit;
  *e << YAML::Key << "estimated" << YAML::Value << p.estimated;
  *e << YAML::Key << "note" << YAML::Value << p.note;
  *e << YAML::Key << "profile" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (const auto& [x, cost] : p.profile) *e << YAML::Flow << YAML::BeginSeq << x << cost << YAML::EndSeq;
  *e << YAML::EndSeq << YAML::EndMap;
}

EstimatedParameter ParseParameter(const YAML::Node& n, const std::string& path, const char* key) {
  const YAML::Node p = n[key];
  if (!p || !p.IsMap()) throw InputError(path, std::string("missing or malformed '") + key + "'");
  EstimatedParameter out;
  try {
    out.value = p["value"].as<double>();
    out.sigma = p["sigma"].as<double>();
    out.estimated = p["estimated"].as<bool>();
    out.note = p["note"].as<std::string>();
  } catch (const YAML::Exception& ex) {
    throw InputError(path, std::string("'") + key + "': " + ex.what());
  }
  if (!std::isfinite(out.value) || out.value < 0)
    throw InputError(path, std::string("'") + key + ".value' out of range");
  return out;
}

}  // namespace

std::string FormatSensorEstimate(const SensorEstimate& est) {
  YAML::Emitter e;
  e.SetDoublePrecision(6);
  e << YAML::BeginMap;
  e << YAML::Key << "correspondences" << YAML::Value << est.correspondences;
  EmitParameter(&e, "colour_readout_s", est.colour_readout_s, "s");
  EmitParameter(&e, "depth_readout_s", est.depth_readout_s, "s");
  EmitParameter(&e, "depth_sigma_coeff_per_m", est.depth_sigma_coeff_per_m, "1/m");
  e << YAML::EndMap;
  return "# The session's sensor model as align_pairs estimated it (pipeline/registration/sensor_estimate.h).\n"
         "# profile: [candidate, cost] pairs tried; sigma: from the profile's curvature (independent residuals).\n" +
         std::string(e.c_str()) + "\n";
}

SensorEstimate ReadSensorEstimate(const std::string& path) {
  YAML::Node n;
  try {
    n = YAML::Load(ReadFileToString(path));
  } catch (const YAML::Exception& ex) {
    throw InputError(path, std::string("not valid YAML: ") + ex.what());
  }
  if (!n.IsMap()) throw InputError(path, "not a YAML map");
  SensorEstimate e;
  e.colour_readout_s = ParseParameter(n, path, "colour_readout_s");
  e.depth_readout_s = ParseParameter(n, path, "depth_readout_s");
  e.depth_sigma_coeff_per_m = ParseParameter(n, path, "depth_sigma_coeff_per_m");
  e.correspondences = n["correspondences"] ? n["correspondences"].as<int>() : 0;
  return e;
}

void ApplySensorEstimate(const SensorEstimate& e, SensorTiming* timing, PointNoiseModel* noise) {
  timing->colour_readout_s = e.colour_readout_s.value;
  timing->depth_readout_s = e.depth_readout_s.value;
  noise->depth_sigma_coeff_per_m = e.depth_sigma_coeff_per_m.value;
}

}  // namespace recon
