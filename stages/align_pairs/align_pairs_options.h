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

// Sparse feature-point images (source: points; seed 001: ~300 points per image of objects a few dm
// across in a scene of a few m): every point (no organised normals, no voxels), global
// registration and ICP radii of the objects' scale (the values the global-registration tests use
// for such sets).
struct SparsePointsAlignOptions {
  IcpMethod icp_method = IcpMethod::kPointToPoint;  // sparse sets have no reliable local planes
  std::vector<double> radius_schedule_m = {0.05};   // ICP radii after the initial guess, m; fitness at the last
  GlobalRegistrationOptions global = [] {
    GlobalRegistrationOptions g;
    g.normal_radius_m = 0.3;
    g.feature_radius_m = 0.6;
    g.normal_viewpoint = NormalViewpoint::kCentroid;
    g.inlier_distance_m = 0.05;
    g.icp.method = IcpMethod::kPointToPoint;
    g.icp.max_correspondence_distance_m = 0.05;
    return g;
  }();
};

template <class V> void Visit(V& v, SparsePointsAlignOptions& o) {
  v("icp_method", o.icp_method, "", "ICP cost", IcpMethodChoices());
  v("radius_schedule_m", o.radius_schedule_m, "m", "ICP radii after the initial guess, coarse to fine");
  v.Section("global", o.global, "global registration (FPFH + RANSAC + ICP)");
}

// Laser sessions (stages.align_pairs.laser; used by the laser path only, and hashed only for laser
// sessions): each pair by coarse-to-fine ICP on the scans' clouds (registration/scan_pair.h) from
// the first initial guess that registers: the feature fit, then the scans' own odometry
// (10_frames/sensor_odometry.tum, uos .pose), then global registration (no guess).
// Defaults from the scale of indoor scans (rooms, corridors; surfaces 1-30 m away) by a 0.5-degree
// scanner, as the laser registration benchmark set them before its first run: voxels of about three
// point spacings at 2 m; a first radius of ten voxels covers a feature fit's or a wheel odometry's
// error of tens of cm; the last (one voxel, where the fitness is measured) is the spacing of the
// downsampled clouds.
struct LaserAlignOptions {
  double voxel_size_m = 0.05;  // clouds voxel-downsampled before ICP, m; > 0
  // method, iterations, information; its max_correspondence_distance_m is replaced by the schedule.
  IcpOptions icp = [] {
    IcpOptions o;
    o.method = IcpMethod::kPointToPlane;
    o.max_iterations = 50;
    return o;
  }();
  // ICP correspondence radii in voxels, coarse to fine, each stage from the previous result; the
  // fitness is measured at the last one. Each > 0.
  std::vector<double> radius_schedule_voxels = {10, 4, 2, 1};
  // A result whose better-covered scan has a smaller inlier fraction at the last radius is a failed
  // pair; [0, 1].
  double min_fitness = 0.3;
  // Global registration (FPFH + RANSAC + ICP, registration/global_registration.h) when neither the
  // features nor the odometry give a result of min_fitness.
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
  SparsePointsAlignOptions points;  // `points` sessions instead of the clouds' settings above
  // Throws ConfigError naming the field relative to stages.align_pairs.laser.
  void Check() const {
    if (points.radius_schedule_m.empty()) throw ConfigError("needs at least one radius", "points.radius_schedule_m");
    for (double r : points.radius_schedule_m)
      if (!(r > 0)) throw ConfigError("every radius must be > 0", "points.radius_schedule_m");
    if (!(voxel_size_m > 0)) throw ConfigError("must be > 0", "voxel_size_m");
    if (radius_schedule_voxels.empty()) throw ConfigError("needs at least one radius", "radius_schedule_voxels");
    for (double r : radius_schedule_voxels)
      if (!(r > 0)) throw ConfigError("every radius must be > 0", "radius_schedule_voxels");
    icp.Check();  // names "icp.<field>"
    for (const auto& [g, prefix] : {std::pair{&global, "global."}, std::pair{&points.global, "points.global."}}) {
      try {
        g->Check();
      } catch (const ConfigError& e) {  // global_registration.h names its keys "global_registration.<field>"
        const std::string k = e.key().rfind("global_registration.", 0) == 0 ? e.key().substr(20) : e.key();
        throw ConfigError(e.message(), prefix + k);
      }
    }
  }
};

template <class V> void Visit(V& v, LaserAlignOptions& o) {
  v("voxel_size_m", o.voxel_size_m, "m", "clouds voxel-downsampled before ICP", Positive());
  v.Section("icp", o.icp, "ICP on the clouds (its radius is replaced by the schedule)");
  v("radius_schedule_voxels", o.radius_schedule_voxels, "voxels",
    "ICP radii coarse to fine, each from the previous result; fitness at the last");
  v("min_fitness", o.min_fitness, "", "a result whose better-covered scan has less overlap is a failed pair",
    Range(0, 1));
  v("global_fallback", o.global_fallback, "", "global registration when the features and odometry do not register");
  v.Section("global", o.global, "global registration (FPFH + RANSAC + ICP)");
  v.Section("points", o.points, "sparse feature-point images (source: points)");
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
