// Self-calibration of a session's sensor model (core/sensor.h) from the session itself: the colour
// rolling-shutter readout time and the keypoint depth noise coefficient, estimated by align_pairs
// from its own pairwise fits and written to 40_pairwise/sensor_estimate.yaml, which refine_bundle
// applies too.
//
//  - Depth noise: maximum likelihood of depth_sigma_coeff_per_m (sigma_z = coeff * z^2, floored at
//    depth_sigma_min_m) over the residuals r = R src + t - dst of the correspondences the fits kept,
//    each with its first-order covariance (PointNoiseModel::ResidualCovariance):
//      NLL(c) = 1/2 sum_k [ r_k^T C_k(c)^-1 r_k + log det C_k(c) ],
//    minimised over log c by golden-section search. This noise is the effective one of a keypoint's
//    point (depth misregistration at edges and unmodelled timing add to the sensor's random error),
//    which is what the weighted fits need.
//  - Readout time: a profile over candidate readouts (the depth image's readout tied to it, or fixed); at each, the
//  keypoints are resampled at their
//    capture time (capture_timing.h) and every pair refitted; the cost is the robust (Huber) sum of
//    the normalised residuals. The minimum of a parabola through the best grid point and its
//    neighbours is the estimate.
//  - Confidence: a standard deviation from the curvature of each profile at its minimum, assuming
//    independent residuals (optimistic: neighbouring keypoints share errors). A parameter the
//    session does not constrain (a static camera cannot reveal a readout time; a flat profile; too
//    few correspondences) falls back to the job's value, and the estimate says so.
// Units: seconds, metres; residuals in the target camera's frame.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pipeline/config/options.h"
#include "pipeline/core/camera.h"
#include "pipeline/core/sensor.h"

namespace recon {

enum class SensorParameterMode : uint8_t { kEstimate = 0, kFixed = 1 };
Choices<SensorParameterMode> SensorParameterModeChoices();  // "estimate" | "fixed"

// The depth image's readout: tied to the colour's (the Kinect v1 and its kin expose both images
// with a rolling shutter of about the same readout), or the session's depth_readout_s as given.
enum class DepthReadoutMode : uint8_t { kTied = 0, kFixed = 1 };
Choices<DepthReadoutMode> DepthReadoutModeChoices();  // "tied" | "fixed"

struct SensorEstimateOptions {
  // estimate: from the session (fallback: the session's sensor_timing / sensor_noise values);
  // fixed: the session's values as given.
  SensorParameterMode colour_readout = SensorParameterMode::kEstimate;
  SensorParameterMode depth_noise = SensorParameterMode::kEstimate;
  DepthReadoutMode depth_readout = DepthReadoutMode::kTied;
  double readout_max_s = 0.06;  // candidates 0 .. readout_max_s, s; > 0
  int readout_steps = 7;        // candidates on the grid (including 0); >= 3
  int max_pairs = 150;          // the readout profile refits at most this many pairs (evenly spread); >= 10
  // The depth noise is fitted to the kept correspondences of at most this many pairs (evenly spread), so
  // that the correspondences held for it (each pair keeps hundreds) do not grow with the session. >= 10
  int noise_max_pairs = 1000;
  int min_correspondences = 200;  // fewer kept correspondences: nothing is estimated; >= 10
  // A profile whose cost changes by less than this (in units of the NLL, i.e. a likelihood ratio
  // of e^-x) over the whole grid does not constrain its parameter.
  double min_profile_range = 2.0;
  double huber_scale = 3.0;  // readout cost: Huber loss scale on the normalised residual norm; > 0
  void Check() const;
};

template <class V> void Visit(V& v, SensorEstimateOptions& o) {
  v("colour_readout", o.colour_readout, "",
    "colour rolling-shutter readout: estimate from the session, or fixed (sensor_timing.colour_readout_s)",
    SensorParameterModeChoices());
  v("depth_noise", o.depth_noise, "",
    "keypoint depth noise coefficient: estimate from the session, or fixed (sensor_noise.depth_sigma_coeff_per_m)",
    SensorParameterModeChoices());
  v("depth_readout", o.depth_readout, "",
    "depth image readout: tied (= the colour readout, estimated with it) or fixed (sensor_timing.depth_readout_s)",
    DepthReadoutModeChoices());
  v("readout_max_s", o.readout_max_s, "s", "largest readout time tried", Positive());
  v("readout_steps", o.readout_steps, "", "readout times tried on the grid 0 .. readout_max_s", Range(3, 61));
  v("max_pairs", o.max_pairs, "pairs", "the readout profile refits at most this many pairs, evenly spread", Min(10));
  v("noise_max_pairs", o.noise_max_pairs, "pairs",
    "the depth-noise fit uses the kept correspondences of at most this many pairs, evenly spread", Min(10));
  v("min_correspondences", o.min_correspondences, "", "fewer kept correspondences: keep the session's values", Min(10));
  v("min_profile_range", o.min_profile_range, "",
    "a profile flatter than this (NLL units) leaves its parameter at the session's value", Positive());
  v("huber_scale", o.huber_scale, "", "Huber scale of the readout cost, in units of the residual's sigma", Positive());
}

// One kept correspondence under its pair's fitted motion: src in camera i, dst in camera j, the
// fit's target_from_source rotation R and translation t.
struct FittedCorrespondence {
  Eigen::Vector3d src, dst;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

// One estimated parameter.
struct EstimatedParameter {
  double value = 0.0;                              // the value used from now on
  double sigma = 0.0;                              // its standard deviation (0 when not estimated)
  bool estimated = false;                          // false: value is the session's (fixed by the job, or a fallback)
  std::string note;                                // why it was not estimated, or "estimated"
  std::vector<std::pair<double, double>> profile;  // (candidate, cost) in the order tried
};

struct SensorEstimate {
  EstimatedParameter colour_readout_s;
  EstimatedParameter depth_readout_s;  // tied: the colour's value and note
  EstimatedParameter depth_sigma_coeff_per_m;
  int correspondences = 0;  // kept correspondences the estimate used
  // One line for the stage summary.
  std::string Summary() const;
};

// The NLL above of coefficient c over the correspondences (noise: the model whose coefficient is
// replaced by c).
double DepthNoiseNll(const std::vector<FittedCorrespondence>& corr, const Intrinsics& k, PointNoiseModel noise,
                     double coeff_per_m);
// The maximum-likelihood coefficient in [lo, hi] (golden section on log c) with its profile.
EstimatedParameter EstimateDepthNoise(const std::vector<FittedCorrespondence>& corr, const Intrinsics& k,
                                      const PointNoiseModel& noise, double lo, double hi,
                                      const SensorEstimateOptions& o);
// Robust cost of a set of fits (the readout profile's cost): sum_k Huber(|L_k^-1 r_k|), L L^T = C_k.
double RobustFitCost(const std::vector<FittedCorrespondence>& corr, const Intrinsics& k, const PointNoiseModel& noise,
                     double huber_scale);
// The minimum of a profile sampled on increasing candidates (parabola through the best point and its
// neighbours; an end point stays), its sigma from the curvature of cost = NLL, and whether the
// profile constrains it (range >= min_range and sigma <= max_sigma). fallback: the value when it
// does not.
EstimatedParameter MinimumOfProfile(const std::vector<std::pair<double, double>>& profile, double fallback,
                                    double min_range, double max_sigma);

// 40_pairwise/sensor_estimate.yaml.
inline constexpr const char* kSensorEstimateName = "sensor_estimate.yaml";
std::string FormatSensorEstimate(const SensorEstimate& e);
// Throws InputError naming the file when it is missing or malformed.
SensorEstimate ReadSensorEstimate(const std::string& path);
// The sensor model with the estimate's values in place.
void ApplySensorEstimate(const SensorEstimate& e, SensorTiming* timing, PointNoiseModel* noise);

}  // namespace recon
