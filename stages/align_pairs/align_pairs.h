// Stage align_pairs: 30_correspondences/ (+ frames, features) -> 40_pairwise/.
//
// Per pair: the closed-form SVD fit of the kept 3-D correspondences, iterated as in seed 000
// (drop the worst pairs, refit, until the MSE is under max_mse_m2), optionally refined by ICP on
// the two depth images (point-to-point, point-to-plane, generalized; PCL), with a 6x6
// information matrix (translation first, then rotation; registration/information.h), fitness,
// inlier RMSE, iterations and a converged flag. When a frame's depth image was taken at another
// time than its colour image (TUM), the keypoints' 3-D points are resampled at the depth's capture
// time with the motion of a first pass and every pair is aligned again (capture_timing). The chained odometry (consecutive pairs) is the
// trajectory; a failed pair is bridged by the documented fallback and marked.
// Artifacts (in <workspace>/<session>/40_pairwise/):
//   edges.bin        every pair's edge (pipeline/registration/edge_file.h)
//   edges.tsv        the same as text
//   trajectory.tum   odometry, camera-to-world (world = first frame's camera), source timestamps
//   metrics.json / metrics.txt, trajectory_top.png, ate_error.png   when reference poses exist:
//                    ATE (TUM protocol) and RPE per frame and per second, and plots
//   manifest.yaml    written last
// OpenMP over pairs; identical output for any thread count.
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/stage/stage.h"
#include "pipeline/eval/trajectory_metrics.h"
#include "pipeline/registration/pair_alignment.h"

namespace recon {

// Colour/depth capture-time offset compensation (pipeline/registration/capture_timing.h): after a
// first pass, each frame's keypoint points are resampled in its depth image at the pose the
// odometry gives the depth's capture time, and every pair is aligned again. Frames whose depth
// and colour timestamps agree (synthetic, 7-Scenes, Open3D folders) are left as they are.
struct CaptureTimingOptions {
  bool compensate = true;     // resample keypoint depth at the depth image's capture time
  int passes = 1;             // resample-and-realign passes after the first alignment
  double min_delay_s = 5e-4;  // s, frames with a smaller |depth - colour| time offset are left alone
};

// fit, refine, icp, information_sigma_m: pipeline/registration/pair_alignment.h.
struct AlignPairsOptions : PairAlignmentOptions {
  // RANSAC's set-aside matches consistent with the first fit under the noise model join a second
  // fit (pair_alignment.h ConsistentWithMotion). Odometry ATE RMSE off -> on (3 sigma, 5 cm),
  // benchmarks/peers/peers.yaml sessions: fr1/rpy 0.88 -> 0.72 cm (2 / 4 sigma: 0.73 / 0.67;
  // 3 cm / 10 cm cap: 0.71 / 0.71); synthetic near / middle / far trail 0.08 / 0.10 / 0.24 ->
  // 0.08 / 0.08 / 0.20 cm; fr1/desk 0.22 -> 0.21 cm; 7-Scenes kitchen (250 frames) 2.30 -> 2.56 cm,
  // although its RPE is no worse (per frame 0.43 cm / 0.211 deg -> 0.43 cm / 0.209 deg, over 1 s
  // 2.91 cm / 1.89 deg -> 2.95 cm / 1.77 deg): its colour and depth are not registered, and any
  // matches beyond the tight kept set cost it ATE (a 3 cm or no cap instead: 2.65 / 2.60 cm).
  ReadmitOptions readmit;
  CaptureTimingOptions capture_timing;
  // Failed consecutive pair: constant_velocity (the last measured step) | identity | icp (depth-only
  // ICP from the last measured step, icp_rescue; constant velocity when it is rejected).
  std::string fallback = "icp";
  IcpRescueOptions icp_rescue;
  TrajectoryMetricsOptions evaluation;
  double max_failed_fraction = 0.5;             // share of failed pairs above which the stage fails
  void Check() const;
};

template <class V> void Visit(V& v, IterativeFitOptions& o) {
  v("max_mse_m2", o.max_mse_m2, "m^2", "converged when the inliers' mean squared residual is below", Positive());
  v("max_mean_residual_m", o.max_mean_residual_m, "m", "also require mean |residual| (eq. 3) below this (0 = off)", Min(0));
  v("max_iterations", o.max_iterations, "", "fits at most", Min(1));
  v("rejection", o.rejection, "", "which pairs are dropped between fits",
    Choices<OutlierRejection>({{"sigma", OutlierRejection::kSigma}, {"fraction", OutlierRejection::kFraction}}));
  v("sigma_factor", o.sigma_factor, "", "sigma: drop residuals above this many RMS", Positive());
  v("drop_fraction", o.drop_fraction, "", "fraction: drop this share of the worst per fit", Range(1e-6, 0.999999));
  v("min_inliers", o.min_inliers, "", "never fit fewer points", Min(3));
  v("min_inlier_fraction", o.min_inlier_fraction, "", "never keep fewer than this share of the input", Range(0, 1));
}
template <class V> void Visit(V& v, DepthCloudOptions& o) {
  v("pixel_stride", o.pixel_stride, "px", "sample every n-th pixel", Min(1));
  v("voxel_size_m", o.voxel_size_m, "m", "voxel-grid downsampling after sampling (0 = off)", Min(0));
  v("min_depth_m", o.min_depth_m, "m", "ignore depth below", Min(0));
  v("max_depth_m", o.max_depth_m, "m", "ignore depth above", Positive());
  v("compute_normals", o.compute_normals, "", "estimate normals (needed by point_to_plane)");
  v("normal_radius_px", o.normal_radius_px, "px", "normal window radius", Min(1));
  v("normal_max_depth_jump", o.normal_max_depth_jump, "", "window pixels off by more than this share of z are ignored", Positive());
  v("normal_min_neighbors", o.normal_min_neighbors, "", "minimum valid window pixels for a normal", Min(3));
}
template <class V> void Visit(V& v, IcpOptions& o) {
  v("method", o.method, "", "ICP cost",
    Choices<IcpMethod>({{"point_to_point", IcpMethod::kPointToPoint},
                        {"point_to_plane", IcpMethod::kPointToPlane},
                        {"generalized", IcpMethod::kGeneralized}}));
  v("max_correspondence_distance_m", o.max_correspondence_distance_m, "m", "pairs farther apart are ignored", Positive());
  v("max_iterations", o.max_iterations, "", "ICP iterations", Min(1));
  v("transformation_epsilon", o.transformation_epsilon, "", "stop when the last step moved less", Min(0));
  v("fitness_epsilon", o.fitness_epsilon, "", "stop when the MSE changes relatively less", Min(0));
  v("gicp_k_neighbors", o.gicp_k_neighbors, "", "GICP covariance neighbours", Min(3));
  v("information_sigma_m", o.information_sigma_m, "m", "noise of one ICP residual for the information", Positive());
  v("information_max_points", o.information_max_points, "", "the information counts at most this many inliers (0 = all)",
    Min(0));
  v.Section("cloud", o.cloud, "how depth images become clouds");
}
template <class V> void Visit(V& v, TrajectoryMetricsOptions& o) {
  v("max_dt_s", o.max_dt_s, "s", "estimate/ground-truth association tolerance (TUM: 0.02)", Positive());
  v("offset_s", o.offset_s, "s", "time offset added to the ground-truth stamps");
  v("with_scale", o.with_scale, "", "align in Sim(3) instead of SE(3)");
  v("rpe_delta_frames", o.rpe_delta_frames, "frames", "RPE delta in frames", Min(1));
  v("rpe_delta_s", o.rpe_delta_s, "s", "RPE delta in seconds", Positive());
  v("rpe_time_tolerance_s", o.rpe_time_tolerance_s, "s", "partner of t + delta must be this close", Positive());
}
template <class V> void Visit(V& v, WeightedFitOptions& o) {
  v("enabled", o.enabled, "", "refit the SVD inliers by maximum likelihood under the session's sensor_noise");
  v("max_iterations", o.fit.max_iterations, "", "Gauss-Newton steps", Min(1));
  v("huber_scale", o.fit.huber_scale, "", "Huber threshold on the Mahalanobis residual, sigma units (0 = none)", Min(0));
}
template <class V> void Visit(V& v, IcpRescueOptions& o) {
  v("coarse_distance_m", o.coarse_distance_m, "m", "correspondence distance of the first (coarse) ICP run", Positive());
  v("min_fitness", o.min_fitness, "", "accept when this share of source points has a close target point", Range(0, 1));
  v("max_inlier_rmse_m", o.max_inlier_rmse_m, "m", "accept when their RMS distance is below", Positive());
}
template <class V> void Visit(V& v, ReadmitOptions& o) {
  v("enabled", o.enabled, "", "refit with RANSAC's set-aside matches that agree with the first fit under the sensor noise");
  v("max_sigmas", o.max_sigmas, "sigma", "Mahalanobis gate of a set-aside match under the sensor noise model", Positive());
  v("max_residual_m", o.max_residual_m, "m", "and at most this 3-D residual to the first fit", Positive());
}
template <class V> void Visit(V& v, CaptureTimingOptions& o) {
  v("compensate", o.compensate, "", "resample keypoint depth where the depth image saw it (colour/depth time offset)");
  v("passes", o.passes, "", "resample-and-realign passes after the first alignment", Range(1, 5));
  v("min_delay_s", o.min_delay_s, "s", "frames with a smaller depth-colour time offset are left alone", Min(0));
}
template <class V> void Visit(V& v, AlignPairsOptions& o) {
  v.Section("fit", o.fit, "closed-form SVD fit iterated to an MSE threshold (seed 000 step 9)");
  v.Section("weighted_fit", o.weighted_fit, "maximum-likelihood refit of the SVD inliers under the sensor noise model");
  v.Section("readmit", o.readmit, "second fit with RANSAC's set-aside matches that agree with the first");
  v("refine", o.refine, "", "dense refinement after the feature fit: none or icp", OneOf({"none", "icp"}));
  v.Section("icp", o.icp, "ICP refinement (PCL)");
  v("information_sigma_m", o.information_sigma_m, "m", "noise of one feature correspondence (information matrix)",
    Positive());
  v("fallback", o.fallback, "", "failed consecutive pair: constant_velocity, identity, or icp (ICP from constant velocity)",
    OneOf({"constant_velocity", "identity", "icp"}));
  v.Section("icp_rescue", o.icp_rescue, "fallback icp: acceptance of the depth-only alignment");
  v.Section("capture_timing", o.capture_timing, "colour/depth capture-time offset compensation (TUM: up to 20 ms)");
  v.Section("evaluation", o.evaluation, "ATE/RPE against the reference poses (TUM protocol)");
  v("max_failed_fraction", o.max_failed_fraction, "", "share of failed pairs above which the stage fails", Range(0, 1));
}

AlignPairsOptions AlignPairsOptionsFromJob(const JobSpec& job);
const StageDef& AlignPairsStage();

}  // namespace recon
