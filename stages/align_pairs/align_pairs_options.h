// The options of stage align_pairs (stages.align_pairs of the job), header only: refine_bundle
// aligns its loops with them and hashes them into its configuration without linking the stage.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/stage/stage.h"
#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/registration/capture_timing.h"
#include "pipeline/registration/global_registration.h"
#include "pipeline/registration/icp.h"
#include "pipeline/registration/pair_alignment.h"
#include "pipeline/registration/sensor_estimate.h"

namespace recon {

// How a failed consecutive pair is bridged in the odometry.
enum class OdometryFallback : uint8_t { kConstantVelocity = 0, kIdentity = 1, kIcp = 2 };
inline Choices<OdometryFallback> OdometryFallbackChoices() {
  return {{"constant_velocity", OdometryFallback::kConstantVelocity},
          {"identity", OdometryFallback::kIdentity},
          {"icp", OdometryFallback::kIcp}};
}

// Laser sessions (stages.align_pairs.laser; used by the laser path only, and hashed only for laser
// sessions): the feature fit refined by ICP on the scans' clouds, with global registration when the
// features give no fit or the ICP overlap stays low. The ICP radius covers the feature fit's error
// on room-scale scans.
struct LaserAlignOptions {
  double voxel_size_m = 0.03;  // clouds voxel-downsampled before ICP, m; > 0
  IcpOptions icp = [] {
    IcpOptions o;
    o.method = IcpMethod::kPointToPlane;
    o.max_correspondence_distance_m = 0.1;
    o.max_iterations = 50;
    return o;
  }();
  // A second ICP at this radius from the first's result (fine matching), m; > 0.
  double fine_correspondence_distance_m = 0.04;
  double min_fitness = 0.3;  // an ICP result with less overlap is a failed pair; [0, 1]
  // Global registration (FPFH + RANSAC + ICP, registration/global_registration.h) when the features
  // fail or their ICP fitness is below min_fitness; the better-fitting result is kept.
  bool global_fallback = true;
  GlobalRegistrationOptions global = [] {
    GlobalRegistrationOptions g;
    // Room- and corridor-scale scans: descriptors on a coarser grid than the ICP clouds, radii a
    // few voxels wide; the ICP radius covers the RANSAC inlier distance.
    g.voxel_size_m = 0.15;
    g.normal_radius_m = 0.4;
    g.feature_radius_m = 1.0;
    g.normal_viewpoint = NormalViewpoint::kOrigin;
    g.mutual_filter = true;
    g.inlier_distance_m = 0.15;
    g.icp.method = IcpMethod::kPointToPlane;
    g.icp.max_correspondence_distance_m = 0.2;
    g.icp.max_iterations = 50;
    return g;
  }();
  // Throws ConfigError naming the field relative to stages.align_pairs.laser.
  void Check() const {
    if (!(voxel_size_m > 0)) throw ConfigError("must be > 0", "voxel_size_m");
    if (!(fine_correspondence_distance_m > 0)) throw ConfigError("must be > 0", "fine_correspondence_distance_m");
    icp.Check();  // names "icp.<field>"
    try {
      global.Check();
    } catch (const ConfigError& e) {  // global_registration.h names its keys "global_registration.<field>"
      const std::string k = e.key().rfind("global_registration.", 0) == 0 ? e.key().substr(20) : e.key();
      throw ConfigError(e.message(), "global." + k);
    }
  }
};

template <class V> void Visit(V& v, LaserAlignOptions& o) {
  v("voxel_size_m", o.voxel_size_m, "m", "clouds voxel-downsampled before ICP", Positive());
  v.Section("icp", o.icp, "ICP from the feature fit (coarse radius)");
  v("fine_correspondence_distance_m", o.fine_correspondence_distance_m, "m", "second ICP from the first's result",
    Positive());
  v("min_fitness", o.min_fitness, "", "an ICP result with less overlap is a failed pair", Range(0, 1));
  v("global_fallback", o.global_fallback, "", "global registration when the features fail or fit poorly");
  v.Section("global", o.global, "global registration (FPFH + RANSAC + ICP)");
}

// Hybrid alignment of RGB-D odometry pairs. Principle: an odometry feature fit is weak when the
// project would not accept it as a loop closure (refine_bundle's loop test, the defaults of
// stages.refine_bundle.loops.min_inliers / max_inlier_rmse_m: fewer inliers, or a higher inlier
// RMSE). A weak pair is also aligned densely (registration/dense_rgbd.h, colour + depth) from the
// feature fit and from the neighbouring (last measured) motion; a dense result replaces the fit
// when it passes icp_rescue's depth test (the standard depth-only edges meet) and has a lower
// truncated depth cost (TruncatedAlignmentCost, the residual the candidates share). Failed pairs
// (fallback icp) get the dense candidates from the neighbouring motion and from the depth-only ICP
// rescue's result; the rescue stays only when no dense result passes.
struct HybridAlignOptions {
  bool enabled = true;
  int min_inliers = 20;             // a feature fit with fewer inliers is weak
  double max_inlier_rmse_m = 0.02;  // or with a higher inlier RMSE, m
};
template <class V> void Visit(V& v, HybridAlignOptions& o) {
  v("enabled", o.enabled, "", "weak feature fits also aligned densely; the better by the shared depth cost kept");
  v("min_inliers", o.min_inliers, "", "a feature fit with fewer inliers is weak (refine_bundle's loop test)", Min(3));
  v("max_inlier_rmse_m", o.max_inlier_rmse_m, "m", "or with a higher inlier RMSE (refine_bundle's loop test)",
    Positive());
}

// fit, refine, icp, information_sigma_m: pipeline/registration/pair_alignment.h.
struct AlignPairsOptions : PairAlignmentOptions {
  // RANSAC's set-aside matches consistent with the first fit under the noise model join a second
  // fit (pair_alignment.h ConsistentWithMotion): the tight kept set leaves out correct far matches.
  // It helps every peers session but 7-Scenes, whose colour and depth are not registered, so any
  // match beyond the kept set costs it ATE (figures:
  // benchmarks/accuracy/results/2026-12-18-figures-from-comments.md).
  ReadmitOptions readmit;
  CaptureTimingOptions capture_timing;
  // The session's colour readout time and keypoint depth noise, estimated from its own fits before
  // the final alignment (registration/sensor_estimate.h; 40_pairwise/sensor_estimate.yaml).
  SensorEstimateOptions sensor_estimate;
  // Failed consecutive pair: constant_velocity (the last measured step) | identity | icp
  // (depth-only ICP from the last measured step, icp_rescue; constant velocity when it is
  // rejected).
  OdometryFallback fallback = OdometryFallback::kIcp;
  IcpRescueOptions icp_rescue;
  HybridAlignOptions hybrid;  // RGB-D sessions only (above)
  TrajectoryMetricsOptions evaluation;
  double max_failed_fraction = 0.5;  // share of failed pairs above which the stage fails
  LaserAlignOptions laser;           // laser sessions only (above)
  // Throws ConfigError naming "stages.align_pairs.<field>".
  void Check() const {
    CheckUnder("stages.align_pairs.fit.", [&] { fit.Check(); });
    CheckUnder("stages.align_pairs.", [&] { icp.Check(); });
    CheckUnder("stages.align_pairs.sensor_estimate.", [&] { sensor_estimate.Check(); });
    CheckUnder("stages.align_pairs.laser.", [&] { laser.Check(); });
  }
};

template <class V> void Visit(V& v, AlignPairsOptions& o) {
  v.Section("fit", o.fit, "closed-form SVD fit iterated to an MSE threshold (seed 000 step 9)");
  v.Section("weighted_fit", o.weighted_fit, "maximum-likelihood refit of the SVD inliers under the sensor noise model");
  v.Section("readmit", o.readmit, "second fit with RANSAC's set-aside matches that agree with the first");
  v("refine", o.refine, "", "dense refinement after the feature fit: none or icp", PairRefinementChoices());
  v.Section("icp", o.icp, "ICP refinement (PCL)");
  v("information_sigma_m", o.information_sigma_m, "m", "noise of one feature correspondence (information matrix)",
    Positive());
  v("fallback", o.fallback, "",
    "failed consecutive pair: constant_velocity, identity, or icp (ICP from constant velocity)",
    OdometryFallbackChoices());
  v.Section("icp_rescue", o.icp_rescue, "fallback icp: acceptance of the depth-only alignment");
  v.Section("hybrid", o.hybrid, "weak or failed feature fits: dense colour+depth alignment, the better kept");
  v.Section("capture_timing", o.capture_timing, "colour/depth capture-time offset compensation (TUM: up to 20 ms)");
  v.Section("sensor_estimate", o.sensor_estimate,
            "colour readout time and keypoint depth noise estimated from the session (sensor_estimate.yaml)");
  v.Section("evaluation", o.evaluation, "ATE/RPE against the reference poses (TUM protocol)");
  v("max_failed_fraction", o.max_failed_fraction, "", "share of failed pairs above which the stage fails", Range(0, 1));
  v.Section("laser", o.laser, "laser sessions: ICP on the scans, global registration fallback");
}

// The options' text in the config hash: the laser section only for laser sessions (RGB-D hashes do
// not depend on it).
inline std::string AlignPairsHashYaml(const AlignPairsOptions& o, bool laser_session) {
  return laser_session ? OptionsToYaml(o) : OptionsToYamlWithout(o, "laser");
}

inline AlignPairsOptions AlignPairsOptionsFromJob(const JobSpec& job) {
  return StageOptionsFromJob<AlignPairsOptions>(job, StageId::kAlignPairs);
}

}  // namespace recon
