#include "pipeline/correspondence/filter_chain.h"

#include <algorithm>
#include <chrono>

#include "pipeline/config/check.h"
#include "pipeline/core/error.h"
#include "pipeline/correspondence/filter_chain_options.h"
#include "pipeline/correspondence/seeding.h"

namespace recon {
namespace {

using Clock = std::chrono::steady_clock;

double Us(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::micro>(b - a).count(); }

}  // namespace

const char* ToString(PairStatus s) {
  switch (s) {
    case PairStatus::kOk:
      return "ok";
    case PairStatus::kTooFewMatches:
      return "too_few_matches";
    case PairStatus::kTooFewWithDepth:
      return "too_few_with_depth";
    case PairStatus::kTooFewInliers:
      return "too_few_inliers";
  }
  return "unknown";
}

const std::vector<std::string>& KnownFilterSteps() {
  static const std::vector<std::string> k = {"angle", "lift",      "distance", "rigid_distance",
                                             "area",  "curvature", "ransac"};
  return k;
}

bool IsThreeDStep(const std::string& name) { return name != "angle" && name != "lift"; }

void FilterChainOptions::Check() const {
  bool lifted = false;
  std::vector<std::string> seen;
  for (const std::string& s : steps) {
    const auto& known = KnownFilterSteps();
    if (std::find(known.begin(), known.end(), s) == known.end())
      throw ConfigError(
          "unknown filter step '" + s + "' (expected angle, lift, distance, rigid_distance, area, curvature, ransac)",
          "steps");
    if (std::find(seen.begin(), seen.end(), s) != seen.end())
      throw ConfigError("filter step '" + s + "' listed twice", "steps");
    seen.push_back(s);
    if (s == "lift") lifted = true;
    if (IsThreeDStep(s) && !lifted) throw ConfigError("3-D filter step '" + s + "' must come after 'lift'", "steps");
  }
  CheckLimits(*this);
  CheckUnder("angle.", [&] { angle.Check(); });
  CheckUnder("lift.", [&] { lift.Check(); });
  CheckUnder("distance.", [&] { distance.Check(); });
  CheckUnder("rigid_distance.", [&] { rigid_distance.Check(); });
  CheckUnder("area.", [&] { area.Check(); });
  CheckUnder("curvature.", [&] { curvature.Check(); });
  CheckUnder("ransac.", [&] { ransac.Check(); });
}

FilterChainOptions FilterChainOptions::Paper() {
  FilterChainOptions o;
  o.steps = {"angle", "lift", "distance", "area", "curvature"};
  o.distance.centre = CentreEstimate::kMean;
  o.area.relative_tolerance = 0.0;
  o.area.selection = TriangleSelection::kNearest;
  return o;
}

int FilterChainResult::Count(RejectReason r) const {
  return static_cast<int>(std::count(reasons.begin(), reasons.end(), r));
}

FilterChainResult ApplyFilterChain(const FilterChainOptions& opts, const std::vector<Match>& matches,
                                   const FrameKeypoints& source, const FrameKeypoints& target, uint64_t pair_seed) {
  const Clock::time_point t_start = Clock::now();
  FilterChainResult res;
  auto has = [&](const char* n) { return std::find(opts.steps.begin(), opts.steps.end(), n) != opts.steps.end(); };
  if (has("lift") &&
      ((source.points.empty() && !source.pixels.empty()) || (target.points.empty() && !target.pixels.empty())))
    throw InputError("correspondences", "the lift step needs per-keypoint points (LiftKeypoints) for both frames");
  if (has("curvature") &&
      ((source.curvatures.empty() && !source.pixels.empty()) || (target.curvatures.empty() && !target.pixels.empty())))
    throw InputError("correspondences",
                     "the curvature step needs per-keypoint curvatures (ComputeKeypointCurvatures) for both frames");
  if (has("angle") && source.image_width <= 0)
    throw InputError("correspondences",
                     "the angle step needs the image width, got " + std::to_string(source.image_width));

  CorrespondenceSet set = GatherCorrespondences(matches, source.pixels, target.pixels, source.points, target.points,
                                                source.curvatures, target.curvatures);
  for (const std::string& s : opts.steps) res.steps.push_back(StepReport{s});

  bool lifted = false, failed = false;
  if (static_cast<int>(matches.size()) < opts.min_matches) {
    res.status = PairStatus::kTooFewMatches;
    failed = true;
  }
  for (size_t k = 0; k < opts.steps.size() && !failed; ++k) {
    const std::string& name = opts.steps[k];
    StepReport& rep = res.steps[k];
    const uint64_t seed = StepSeed(pair_seed, name);
    const Clock::time_point t0 = Clock::now();
    FilterStats st;
    if (name == "angle") {
      st = AngleFilter(opts.angle, source.image_width, &set);
    } else if (name == "lift") {
      st = LiftFilter(opts.lift, &set);
      lifted = true;
    } else if (name == "distance") {
      st = DistanceFilter(opts.distance, &set);
    } else if (name == "rigid_distance") {
      st = RigidDistanceFilter(opts.rigid_distance, seed, &set);
    } else if (name == "area") {
      st = AreaFilter(opts.area, seed, &set);
    } else if (name == "curvature") {
      st = CurvatureFilter(opts.curvature, &set);
    } else if (name == "ransac") {
      st = RansacFilter(opts.ransac, seed, &set, &res.ransac);
      res.has_transform = res.ransac.ok;
      if (res.ransac.ok) res.target_from_source = res.ransac.target_from_source;
    } else {
      RECON_CHECK(false && "step names are validated by Check()");
    }
    rep.time_us = Us(t0, Clock::now());
    rep.ran = true;
    rep.input = st.input;
    rep.rejected = st.rejected;
    rep.iterations = st.iterations;
    const int kept = set.NumKept();
    if (!lifted && kept < opts.min_matches) {
      res.status = PairStatus::kTooFewMatches;
      failed = true;
    } else if (name == "lift" && kept < opts.min_with_depth) {
      res.status = PairStatus::kTooFewWithDepth;
      failed = true;
    } else if (lifted && name != "lift" && (kept < opts.min_inliers || (name == "ransac" && !res.ransac.ok))) {
      res.status = PairStatus::kTooFewInliers;
      failed = true;
    }
  }
  res.reasons = set.reason;
  res.kept = set.KeptIndices();
  res.total_time_us = Us(t_start, Clock::now());
  return res;
}

}  // namespace recon
